//! Episode strips: a policy executed step by step, drawn as rows of frames in the manner of
//! a film strip (the paper's Fig. 7 shows its robot executing the learned policy as a row
//! of snapshots). Each frame shows the slots of a state with the objects in them as simple
//! glyphs (circles and squares of a relative size) and the state's caption; between two
//! frames an arrow carries the action taken and its outcome, and the acted-on slot of the
//! frame before it is outlined. A frame may be marked invalid (a failed task state).
//!
//! The layout is computed from the data alone (fixed frame and gap sizes, text measured
//! with the embedded font), so the bytes are deterministic.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use serde::{Deserialize, Serialize};

use crate::FigureError;
use crate::chart::{Figure, Paint, png_of, svg_of};
use crate::graph::{Pen, rounded_rect, text_size};
use crate::style::Rgb;

/// The outline of an object glyph.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GlyphShape {
    /// Nothing in the slot.
    #[default]
    Empty,
    Circle,
    Square,
}

/// What one slot holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Glyph {
    pub shape: GlyphShape,
    /// Size relative to the slot, in (0, 1].
    pub size: f64,
    pub color: Rgb,
    /// Short text under the glyph (e.g. "Box").
    pub label: String,
}

impl Glyph {
    /// An empty slot.
    pub fn empty() -> Self {
        Glyph {
            shape: GlyphShape::Empty,
            size: 1.0,
            color: Rgb(0, 0, 0),
            label: String::new(),
        }
    }
}

/// One state of an episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StripFrame {
    /// Shown above the slots (e.g. "(Box, ball)").
    pub caption: String,
    /// One glyph per slot, in the strip's slot order.
    pub slots: Vec<Glyph>,
    /// The state is a failure state: the slots are crossed out.
    #[serde(default)]
    pub invalid: bool,
    /// The slot acted on from this frame (outlined), if any.
    #[serde(default)]
    pub acting: Option<usize>,
}

/// The transition from one frame to the next.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StripStep {
    /// Above the arrow (e.g. "GrL").
    pub action: String,
    /// Below the arrow (e.g. "removed").
    pub outcome: String,
}

/// One episode: frames and the steps between them (`steps.len() + 1 == frames.len()`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StripRow {
    /// Left of the row (e.g. "rollout 0").
    pub label: String,
    /// Under the label (e.g. "seed 123 · goal in 2 steps").
    pub note: String,
    pub frames: Vec<StripFrame>,
    pub steps: Vec<StripStep>,
}

/// Episodes drawn one row each.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeStrip {
    pub title: String,
    /// Names under the slots (e.g. Left, Right).
    pub slot_names: Vec<String>,
    pub rows: Vec<StripRow>,
}

const MARGIN: f64 = 18.0;
const TITLE_H: f64 = 40.0;
const SLOT: f64 = 62.0;
const SLOT_GAP: f64 = 12.0;
const FRAME_PAD: f64 = 10.0;
const CAPTION_H: f64 = 24.0;
const NAME_H: f64 = 20.0;
const ARROW_W: f64 = 96.0;
const ROW_GAP: f64 = 22.0;
const CAPTION_FONT: f64 = 15.0;
const SMALL_FONT: f64 = 12.5;
const LABEL_FONT: f64 = 15.0;

impl EpisodeStrip {
    /// SVG at the strip's natural size.
    pub fn render_svg(&self) -> Result<String, FigureError> {
        svg_of(self)
    }

    /// PNG of `width`×`height` pixels (the strip scaled uniformly and centred).
    pub fn render_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        png_of(self, width, height)
    }

    fn frame_w(&self) -> f64 {
        let n = self.slot_names.len().max(1) as f64;
        2.0 * FRAME_PAD + n * SLOT + (n - 1.0) * SLOT_GAP
    }

    fn frame_h(&self) -> f64 {
        CAPTION_H + SLOT + NAME_H + 2.0 * FRAME_PAD
    }

    fn label_w(&self) -> f64 {
        self.rows
            .iter()
            .flat_map(|r| {
                [
                    text_size(&r.label, LABEL_FONT).map_or(0.0, |s| s.0),
                    text_size(&r.note, SMALL_FONT).map_or(0.0, |s| s.0),
                ]
            })
            .fold(0.0, f64::max)
            .min(260.0)
            + 16.0
    }

    fn size(&self) -> (f64, f64) {
        let frames = self.rows.iter().map(|r| r.frames.len()).max().unwrap_or(1) as f64;
        let w = 2.0 * MARGIN + self.label_w() + frames * self.frame_w() + (frames - 1.0) * ARROW_W;
        let title = text_size(&self.title, 19.0).map_or(0.0, |s| s.0) + 2.0 * MARGIN;
        let rows = self.rows.len().max(1) as f64;
        let h = MARGIN + TITLE_H + rows * self.frame_h() + (rows - 1.0) * ROW_GAP + MARGIN;
        (w.max(title), h)
    }
}

impl Figure for EpisodeStrip {
    fn render_svg(&self) -> Result<String, FigureError> {
        EpisodeStrip::render_svg(self)
    }
    fn render_png(&self, width: u32, height: u32) -> Result<Vec<u8>, FigureError> {
        EpisodeStrip::render_png(self, width, height)
    }
}

impl Paint for EpisodeStrip {
    fn figure_name(&self) -> String {
        format!("episode strip \"{}\"", self.title)
    }

    fn natural_size(&self) -> (u32, u32) {
        let (w, h) = self.size();
        (w.ceil() as u32, h.ceil() as u32)
    }

    fn validate(&self) -> Result<(), FigureError> {
        let name = self.figure_name();
        if self.rows.is_empty() {
            return Err(FigureError::data(&name, "rows", "no episode to draw"));
        }
        if self.slot_names.is_empty() {
            return Err(FigureError::data(&name, "slot_names", "no slots to draw"));
        }
        for (i, r) in self.rows.iter().enumerate() {
            if r.frames.is_empty() || r.steps.len() + 1 != r.frames.len() {
                return Err(FigureError::data(
                    &name,
                    format!("row {i}"),
                    format!(
                        "{} frames and {} steps; a row needs one frame more than steps",
                        r.frames.len(),
                        r.steps.len()
                    ),
                ));
            }
            for (k, f) in r.frames.iter().enumerate() {
                if f.slots.len() != self.slot_names.len() {
                    return Err(FigureError::data(
                        &name,
                        format!("row {i} frame {k}"),
                        format!(
                            "{} slots, the strip has {}",
                            f.slots.len(),
                            self.slot_names.len()
                        ),
                    ));
                }
                if f.acting.is_some_and(|s| s >= self.slot_names.len()) {
                    return Err(FigureError::data(
                        &name,
                        format!("row {i} frame {k}"),
                        "the acting slot is not a slot of the strip",
                    ));
                }
                if let Some(g) = f.slots.iter().find(|g| !(g.size > 0.0 && g.size <= 1.0)) {
                    return Err(FigureError::data(
                        &name,
                        format!("row {i} frame {k}"),
                        format!("glyph size {} is outside (0, 1]", g.size),
                    ));
                }
            }
        }
        Ok(())
    }

    fn paint<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        _scale: f64,
    ) -> Result<(), FigureError> {
        let (w, h) = self.size();
        let pen = Pen::fitted(root, (w, h), self.figure_name())?;
        let ink = Rgb(30, 30, 30);
        let grey = Rgb(110, 110, 110);
        pen.text(
            &self.title,
            (w / 2.0, MARGIN),
            19.0,
            Rgb(0, 0, 0),
            HPos::Center,
            VPos::Top,
        )?;
        let (fw, fh, lw) = (self.frame_w(), self.frame_h(), self.label_w());
        for (i, row) in self.rows.iter().enumerate() {
            let top = MARGIN + TITLE_H + i as f64 * (fh + ROW_GAP);
            let mid = top + CAPTION_H + FRAME_PAD + SLOT / 2.0;
            pen.text(
                &row.label,
                (MARGIN, mid - 10.0),
                LABEL_FONT,
                ink,
                HPos::Left,
                VPos::Center,
            )?;
            pen.text(
                &row.note,
                (MARGIN, mid + 10.0),
                SMALL_FONT,
                grey,
                HPos::Left,
                VPos::Center,
            )?;
            for (k, frame) in row.frames.iter().enumerate() {
                let left = MARGIN + lw + k as f64 * (fw + ARROW_W);
                self.frame(&pen, frame, left, top)?;
                if let Some(step) = row.steps.get(k) {
                    let (x0, x1) = (left + fw + 8.0, left + fw + ARROW_W - 8.0);
                    pen.arrow(&[(x0, mid), (x1, mid)], Rgb(60, 60, 60), 2.0)?;
                    let cx = (x0 + x1) / 2.0;
                    pen.text(
                        &step.action,
                        (cx, mid - 8.0),
                        CAPTION_FONT,
                        ink,
                        HPos::Center,
                        VPos::Bottom,
                    )?;
                    pen.text(
                        &step.outcome,
                        (cx, mid + 8.0),
                        SMALL_FONT,
                        grey,
                        HPos::Center,
                        VPos::Top,
                    )?;
                }
            }
        }
        Ok(())
    }
}

impl EpisodeStrip {
    fn frame<DB: DrawingBackend>(
        &self,
        pen: &Pen<'_, DB>,
        frame: &StripFrame,
        left: f64,
        top: f64,
    ) -> Result<(), FigureError> {
        let (fw, fh) = (self.frame_w(), self.frame_h());
        let card = rounded_rect((left + fw / 2.0, top + fh / 2.0), fw, fh, 8.0);
        let background = if frame.invalid {
            Rgb(253, 236, 234)
        } else {
            Rgb(247, 247, 247)
        };
        pen.fill(&card, background)?;
        pen.closed(&card, Rgb(190, 190, 190), 1.0)?;
        pen.text(
            &frame.caption,
            (left + fw / 2.0, top + FRAME_PAD + CAPTION_H / 2.0 - 2.0),
            CAPTION_FONT,
            Rgb(20, 20, 20),
            HPos::Center,
            VPos::Center,
        )?;
        let slot_top = top + FRAME_PAD + CAPTION_H;
        for (s, glyph) in frame.slots.iter().enumerate() {
            let x = left + FRAME_PAD + s as f64 * (SLOT + SLOT_GAP) + SLOT / 2.0;
            let c = (x, slot_top + SLOT / 2.0);
            let slot = rounded_rect(c, SLOT, SLOT, 6.0);
            pen.fill(&slot, Rgb(255, 255, 255))?;
            if frame.acting == Some(s) {
                pen.closed(&slot, Rgb(0x00, 0x72, 0xB2), 3.0)?;
            } else {
                pen.closed(&slot, Rgb(170, 170, 170), 1.2)?;
            }
            let r = 0.42 * SLOT * glyph.size;
            match glyph.shape {
                GlyphShape::Empty => {}
                GlyphShape::Circle => {
                    let outline = crate::graph::ellipse(c, r, r);
                    pen.fill(&outline, glyph.color.lighten(0.35))?;
                    pen.closed(&outline, glyph.color, 1.6)?;
                }
                GlyphShape::Square => {
                    let outline = rounded_rect(c, 1.8 * r, 1.8 * r, 2.0);
                    pen.fill(&outline, glyph.color.lighten(0.35))?;
                    pen.closed(&outline, glyph.color, 1.6)?;
                }
            }
            let under = if glyph.label.is_empty() {
                self.slot_names.get(s).cloned().unwrap_or_default()
            } else {
                format!(
                    "{}: {}",
                    self.slot_names.get(s).map_or("", String::as_str),
                    glyph.label
                )
            };
            pen.text(
                &under,
                (x, slot_top + SLOT + NAME_H / 2.0 + 2.0),
                SMALL_FONT,
                Rgb(90, 90, 90),
                HPos::Center,
                VPos::Center,
            )?;
        }
        if frame.invalid {
            let red = Rgb(0xC0, 0x20, 0x20);
            let (x0, x1) = (left + FRAME_PAD, left + fw - FRAME_PAD);
            let (y0, y1) = (slot_top, slot_top + SLOT);
            pen.line(&[(x0, y0), (x1, y1)], red, 3.0)?;
            pen.line(&[(x0, y1), (x1, y0)], red, 3.0)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strip() -> EpisodeStrip {
        let boxed = Glyph {
            shape: GlyphShape::Square,
            size: 0.8,
            color: Rgb(0xD5, 0x5E, 0x00),
            label: "Box".into(),
        };
        let ball = Glyph {
            shape: GlyphShape::Circle,
            size: 0.5,
            color: Rgb(0x00, 0x72, 0xB2),
            label: "ball".into(),
        };
        let frame = |caption: &str, slots: Vec<Glyph>, acting| StripFrame {
            caption: caption.into(),
            slots,
            invalid: false,
            acting,
        };
        EpisodeStrip {
            title: "Execution".into(),
            slot_names: vec!["Left".into(), "Right".into()],
            rows: vec![StripRow {
                label: "rollout 0".into(),
                note: "goal in 2 steps".into(),
                frames: vec![
                    frame("(Box, ball)", vec![boxed, ball.clone()], Some(0)),
                    frame("(E, ball)", vec![Glyph::empty(), ball], Some(1)),
                    frame("(E, E)", vec![Glyph::empty(), Glyph::empty()], None),
                ],
                steps: vec![
                    StripStep {
                        action: "GrL".into(),
                        outcome: "removed".into(),
                    },
                    StripStep {
                        action: "TpR".into(),
                        outcome: "removed".into(),
                    },
                ],
            }],
        }
    }

    #[test]
    fn draws_every_caption_action_and_outcome_deterministically() {
        let s = strip();
        let svg = s.render_svg().unwrap();
        for text in [
            "(Box, ball)",
            "(E, E)",
            "GrL",
            "TpR",
            "removed",
            "rollout 0",
            "Left: Box",
        ] {
            assert!(svg.contains(text), "{text} missing");
        }
        assert_eq!(svg, s.render_svg().unwrap());
        let png = s.render_png(1200, 400).unwrap();
        assert!(png.starts_with(b"\x89PNG"));
        assert_eq!(png, s.render_png(1200, 400).unwrap());
    }

    #[test]
    fn inconsistent_rows_are_named() {
        let mut s = strip();
        s.rows[0].steps.pop();
        let e = s.render_svg().unwrap_err().to_string();
        assert!(
            e.contains("row 0") && e.contains("3 frames and 1 steps"),
            "{e}"
        );
        let mut s = strip();
        s.rows[0].frames[1].slots.pop();
        let e = s.render_svg().unwrap_err().to_string();
        assert!(
            e.contains("row 0 frame 1") && e.contains("1 slots, the strip has 2"),
            "{e}"
        );
        let mut s = strip();
        s.rows[0].frames[0].acting = Some(5);
        assert!(s.render_svg().is_err());
    }
}
