//! The discrete vocabulary shared by the world, the trials and the Baltazar file format:
//! actions, object features and the four perceptions, with the exact state names of
//! `variables.tsv` (Salvi et al. 2012), so that simulated and real tables can be compared.

use serde::{Deserialize, Serialize};

/// One of the robot's motor primitives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Action {
    Grasp,
    Tap,
    Touch,
}

impl Action {
    /// All actions in the index order of `variables.tsv`.
    pub const ALL: [Action; 3] = [Action::Grasp, Action::Tap, Action::Touch];

    /// The state name used in trial tables.
    pub fn name(self) -> &'static str {
        match self {
            Action::Grasp => "grasp",
            Action::Tap => "tap",
            Action::Touch => "touch",
        }
    }

    /// Index in [`Action::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Parses a state name (exact, lower case).
    pub fn from_name(name: &str) -> Option<Action> {
        Action::ALL.into_iter().find(|a| a.name() == name)
    }
}

/// The colour cluster of an object. Colour is a label only: the dynamics never read it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Colour {
    Green1,
    Green2,
    Yellow,
    Blue,
}

impl Colour {
    /// All colours in the index order of `variables.tsv`.
    pub const ALL: [Colour; 4] = [Colour::Green1, Colour::Green2, Colour::Yellow, Colour::Blue];

    /// The state name used in trial tables.
    pub fn name(self) -> &'static str {
        match self {
            Colour::Green1 => "green1",
            Colour::Green2 => "green2",
            Colour::Yellow => "yellow",
            Colour::Blue => "blue",
        }
    }

    /// Index in [`Colour::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Parses a state name (exact, lower case).
    pub fn from_name(name: &str) -> Option<Colour> {
        Colour::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// The shape cluster of an object. Written `ball` in the world file and `circle` in trial
/// tables (the name the Baltazar data uses); both spellings are accepted on input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    #[serde(alias = "circle")]
    Ball,
    Box,
}

impl Shape {
    /// All shapes in the index order of `variables.tsv` (circle, box).
    pub const ALL: [Shape; 2] = [Shape::Ball, Shape::Box];

    /// The state name used in trial tables (`circle` or `box`).
    pub fn name(self) -> &'static str {
        match self {
            Shape::Ball => "circle",
            Shape::Box => "box",
        }
    }

    /// Index in [`Shape::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Parses `circle`, `ball` or `box`.
    pub fn from_name(name: &str) -> Option<Shape> {
        match name {
            "circle" | "ball" => Some(Shape::Ball),
            "box" => Some(Shape::Box),
            _ => None,
        }
    }
}

/// The size cluster of an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Size {
    Small,
    Medium,
    Big,
}

impl Size {
    /// All sizes in the index order of `variables.tsv`.
    pub const ALL: [Size; 3] = [Size::Small, Size::Medium, Size::Big];

    /// The state name used in trial tables.
    pub fn name(self) -> &'static str {
        match self {
            Size::Small => "small",
            Size::Medium => "medium",
            Size::Big => "big",
        }
    }

    /// Index in [`Size::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// Parses a state name (exact, lower case).
    pub fn from_name(name: &str) -> Option<Size> {
        Size::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// One of the four continuous perceptions the Baltazar robot measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Perception {
    ObjVel,
    ObjHandVel,
    HandVel,
    Contact,
}

impl Perception {
    /// All perceptions in table column order.
    pub const ALL: [Perception; 4] = [
        Perception::ObjVel,
        Perception::ObjHandVel,
        Perception::HandVel,
        Perception::Contact,
    ];

    /// The variable name used in table headers.
    pub fn name(self) -> &'static str {
        match self {
            Perception::ObjVel => "ObjVel",
            Perception::ObjHandVel => "ObjHandVel",
            Perception::HandVel => "HandVel",
            Perception::Contact => "Contact",
        }
    }

    /// Index in [`Perception::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The state names of the Baltazar data set, in centroid order.
    pub fn default_states(self) -> &'static [&'static str] {
        match self {
            Perception::ObjVel | Perception::ObjHandVel => &["slow", "medium", "fast"],
            Perception::HandVel => &["slow", "fast"],
            Perception::Contact => &["short", "long"],
        }
    }
}
