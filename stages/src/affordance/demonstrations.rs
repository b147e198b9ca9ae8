//! `record_demonstrations` and `import_demonstrations` (issue 6, item 1): demonstrations of a
//! task policy, recognised by the robot with its affordance network, as an MCAP file
//! (`archive::write_demonstrations`) and as recognised state–action pairs
//! ([`crate::pairs`]) for the task stages.
//!
//! Recording, per step: the state; the demonstrator's true action (its primitive performed by
//! the `robotworld` simulator with the demonstrator actor on an object of the acted-on slot's
//! kind); the effects the robot perceives through the viewpoint, continuous and discretized
//! with its own clusters; the action it recognises with the network from the effects and the
//! object's features (the slot is known from where the demonstrator acted); and the world's
//! transition, drawn from `taskmodel`'s true world (the extracted model plus the task's
//! quirks, e.g. a right tap blocked by a left object).

use engine::ParamError;
use std::collections::BTreeMap;

use archive::{
    DemoStep, Demonstrations, PerceivedEffects, Recognition as RecognitionRecord, Transition,
};
use engine::{InputSpec, OutputSpec, Stage, StageContext, StageError};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robotworld::{ClusterModel, Perception, Viewpoint, World};
use serde::Deserialize;
use taskmodel::{ActionSets, DemoTable, SlotOutcome, Task};

use super::common::{EFFECTS, OBJECT_FEATURES, read_clusters, read_network, read_world};
use super::infer::{Affordances, RecognitionEvidence, argmax};
use super::recognition::{EffectStates, object_states};
use crate::effects::NetworkEffects;
use crate::pairs::{NamedPair, PAIRS_OUTPUT, StateActionPairs};

/// The `task` input of both demonstration kinds.
const TASK_INPUT: InputSpec =
    InputSpec::one("task", "task declaration (datasets/recycling/task.yaml)");

fn read_task(ctx: &StageContext<'_>, name: &str) -> Result<Task, StageError> {
    let source = ctx.input_source(name).unwrap_or("task").to_string();
    Task::from_yaml(ctx.input_text(name)?, &source).map_err(|e| ctx.input_error(name, e))
}

/// A recognised task action, and the posterior over the task actions on its slot.
pub type Recognised = (usize, Vec<(usize, f64)>);

/// Maps recognised network actions to task actions on a known slot.
pub struct ActionMapper<'t> {
    task: &'t Task,
    /// For each network action state: the task primitive whose `network_action` it is.
    primitive_of: Vec<Option<usize>>,
}

impl<'t> ActionMapper<'t> {
    pub fn new(task: &'t Task, aff: &Affordances<'_>) -> Result<Self, StageError> {
        let states = aff.states(aff.action);
        let primitive_of: Vec<Option<usize>> = states
            .iter()
            .map(|s| {
                task.primitives()
                    .iter()
                    .position(|p| p.network_action == *s)
            })
            .collect();
        if primitive_of.iter().all(Option::is_none) {
            return Err(StageError::new(format!(
                "no primitive of task `{}` names one of the network's actions ({})",
                task.name(),
                states.join(", ")
            )));
        }
        Ok(ActionMapper { task, primitive_of })
    }

    /// The task action of primitive `p` on `slot`.
    fn task_action(&self, primitive: usize, slot: usize) -> Option<usize> {
        self.task
            .actions()
            .iter()
            .position(|a| a.primitive == primitive && a.slot == slot)
    }

    /// The most probable network action that the task can perform on `slot`, as a task
    /// action, with the posterior renormalised over those actions (network action order).
    pub fn recognise(&self, posterior: &[f64], slot: usize) -> Option<Recognised> {
        let usable: Vec<(usize, usize)> = (0..posterior.len())
            .filter_map(|k| {
                let p = self.primitive_of.get(k).copied().flatten()?;
                Some((k, self.task_action(p, slot)?))
            })
            .collect();
        let z: f64 = usable.iter().map(|&(k, _)| posterior[k]).sum();
        if usable.is_empty() || z <= 0.0 {
            return None;
        }
        let probs: Vec<f64> = usable.iter().map(|&(k, _)| posterior[k] / z).collect();
        let best = argmax(&probs);
        Some((
            usable[best].1,
            usable
                .iter()
                .zip(&probs)
                .map(|(&(_, a), &q)| (a, q))
                .collect(),
        ))
    }

    /// The network action state of a task action's primitive.
    pub fn network_action(&self, task_action: usize) -> Option<usize> {
        let p = self.task.actions().get(task_action)?.primitive;
        self.primitive_of.iter().position(|&x| x == Some(p))
    }
}

/// Params of `record_demonstrations`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecordParams {
    /// The demonstration column of demos.yaml that is the demonstrator's policy (default Demo1).
    #[serde(default = "default_policy")]
    pub policy: String,
    /// Passes over the column's rows: each pass performs every listed action once in its
    /// state (default 1: the 21 pairs of Demo1).
    #[serde(default = "one")]
    pub passes: usize,
    /// Further episodes: from each demonstrated state in turn, follow the policy (a uniform
    /// choice among the listed actions) through the true world until a state without a
    /// demonstrated action or `max_steps` (default 0).
    #[serde(default)]
    pub episodes: usize,
    #[serde(default = "default_max_steps")]
    pub max_steps: usize,
    /// The demonstrator and viewpoint; default: the world's `viewpoint:` section.
    #[serde(default)]
    pub viewpoint: Option<Viewpoint>,
    /// What the recogniser uses (default effects_and_object).
    #[serde(default = "default_evidence")]
    pub evidence: RecognitionEvidence,
}

fn default_policy() -> String {
    "Demo1".into()
}
fn one() -> usize {
    1
}
fn default_max_steps() -> usize {
    10
}
fn default_evidence() -> RecognitionEvidence {
    RecognitionEvidence::EffectsAndObject
}

/// The stage kind.
pub struct RecordDemonstrations;

impl Stage for RecordDemonstrations {
    type Params = RecordParams;
    const NAME: &'static str = "record_demonstrations";
    const VERSION: u32 = 1;
    const DOC: &'static str = "a simulated demonstrator performs a task policy; the robot perceives and recognises it: MCAP + recognised pairs";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::one(
            "world",
            "world declaration with the viewpoint (datasets/world.yaml)",
        ),
        super::common::OWN_CLUSTERS_INPUT,
        InputSpec::one("network", "the learned affordance network JSON"),
        TASK_INPUT,
        InputSpec::one(
            "demos",
            "demonstration table (datasets/recycling/demos.yaml)",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &[
        OutputSpec::published(
            "demonstrations",
            "demonstrations.mcap",
            "MCAP (jsonschema channels): state, true action, effects, recognition, transition per step",
        ),
        PAIRS_OUTPUT,
        OutputSpec::published(
            "summary",
            "summary.md",
            "every step with its recognition, and the recognition error",
        ),
    ];

    fn validate(&self, p: &RecordParams) -> Vec<ParamError> {
        let mut e = Vec::new();
        crate::limits::repetitions(&mut e, "passes", p.passes, "passes over the demonstration");
        crate::limits::repetitions(&mut e, "episodes", p.episodes, "episodes");
        crate::limits::repetitions(&mut e, "max_steps", p.max_steps, "steps per episode");
        e
    }

    fn run(&self, p: RecordParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let world = read_world(ctx, "world")?;
        let clusters = read_clusters(ctx, "clusters")?;
        let net = read_network(ctx, "network")?;
        let task = read_task(ctx, "task")?;
        let demos_source = ctx.input_source("demos").unwrap_or("demos").to_string();
        let demos = DemoTable::from_yaml(ctx.input_text("demos")?, &demos_source, &task)
            .map_err(|e| ctx.input_error("demos", e))?;
        let plan = demos
            .pairs(&p.policy)
            .map_err(|e| StageError::new(format!("param `policy`: {e}")))?;
        if plan.is_empty() {
            return Err(StageError::new(format!(
                "param `policy`: column `{}` demonstrates no action",
                p.policy
            )));
        }
        let sets = demos
            .action_sets(&p.policy)
            .map_err(|e| StageError::new(format!("param `policy`: {e}")))?;
        let aff = Affordances::new(&net)?;
        let recorder = Recorder::new(
            &world,
            &clusters,
            &aff,
            &task,
            p.viewpoint.unwrap_or(world.viewpoint),
            p.evidence,
        )?;

        let seed = ctx.seed();
        let stream = |name: &str| ChaCha8Rng::seed_from_u64(engine::base::seed::derive(seed, name));
        let mut streams = Streams {
            demonstrator: stream("demonstrator"),
            world: stream("world"),
            policy: stream("policy"),
        };
        let mut steps = Vec::new();
        for pass in 0..p.passes {
            for (k, &(x, a)) in plan.iter().enumerate() {
                steps.push(recorder.step(pass as u32, k as u32, x, a, &mut streams)?);
            }
        }
        let starts: Vec<usize> = (0..task.num_states())
            .filter(|&x| sets.sets[x].as_ref().is_some_and(|s| !s.is_empty()))
            .collect();
        for e in 0..p.episodes {
            let (episode, start) = ((p.passes + e) as u32, starts[e % starts.len()]);
            let run = recorder.episode(&sets, episode, start, p.max_steps, &mut streams)?;
            steps.extend(run);
        }
        let demonstrations = Demonstrations {
            info: record_info(&p, &task, seed),
            steps: steps.iter().map(|s| s.record.clone()).collect(),
        };
        let mcap = archive::write_demonstrations(&demonstrations)
            .map_err(|e| StageError::new(format!("writing the demonstrations MCAP: {e}")))?;
        let pairs = StateActionPairs {
            task: task.name().to_string(),
            pairs: steps.iter().filter_map(|s| s.pair.clone()).collect(),
        };
        let wrong = pairs.recognition_errors();
        ctx.metric("steps", steps.len() as f64);
        ctx.metric("pairs", pairs.pairs.len() as f64);
        ctx.metric("recognition_errors", wrong as f64);
        let summary = summary(&p, &steps, &pairs);
        ctx.output("demonstrations", mcap)?;
        ctx.output_json("pairs", &pairs)?;
        ctx.output("summary", summary.into_bytes())
    }
}

/// The random streams of a recording: the demonstrator's motion and the world's outcomes
/// (one stream each over the passes and then the episodes), and the episodes' choices
/// among the optimal actions.
struct Streams {
    demonstrator: ChaCha8Rng,
    world: ChaCha8Rng,
    policy: ChaCha8Rng,
}

/// The MCAP file's info: what was demonstrated, by whom, how, and the seed.
fn record_info(p: &RecordParams, task: &Task, seed: u64) -> BTreeMap<String, String> {
    let mut info = BTreeMap::new();
    info.insert("task".to_string(), task.name().to_string());
    info.insert("policy".to_string(), p.policy.clone());
    info.insert(
        "demonstrator".to_string(),
        "simulated (robotworld, external viewpoint)".to_string(),
    );
    info.insert("evidence".to_string(), p.evidence.name().to_string());
    info.insert("passes".to_string(), p.passes.to_string());
    info.insert("episodes".to_string(), p.episodes.to_string());
    info.insert("seed".to_string(), seed.to_string());
    info
}

/// One recorded step and its pair (none when the robot perceived nothing to recognise).
struct RecordedStep {
    record: DemoStep,
    pair: Option<NamedPair>,
}

/// Everything a step needs, resolved once.
struct Recorder<'a> {
    world: &'a World,
    clusters: &'a ClusterModel,
    aff: &'a Affordances<'a>,
    task: &'a Task,
    viewpoint: Viewpoint,
    evidence: RecognitionEvidence,
    states: EffectStates,
    mapper: ActionMapper<'a>,
    outcomes: taskmodel::OutcomeTable,
}

impl<'a> Recorder<'a> {
    fn new(
        world: &'a World,
        clusters: &'a ClusterModel,
        aff: &'a Affordances<'a>,
        task: &'a Task,
        viewpoint: Viewpoint,
        evidence: RecognitionEvidence,
    ) -> Result<Self, StageError> {
        let effects = NetworkEffects::new(aff.net)
            .map_err(|e| StageError::new(format!("compiling the junction tree: {e}")))?;
        let outcomes = taskmodel::slot_outcomes(task, &effects)
            .map_err(|e| StageError::new(format!("the true world's outcome table: {e}")))?;
        Ok(Recorder {
            world,
            clusters,
            aff,
            task,
            viewpoint,
            evidence,
            states: EffectStates::new(aff, clusters)?,
            mapper: ActionMapper::new(task, aff)?,
            outcomes,
        })
    }

    /// A world object of the task object's shape and size, drawn by the objects' weights.
    fn world_object<R: Rng + ?Sized>(
        &self,
        task_object: usize,
        rng: &mut R,
    ) -> Result<&'a robotworld::world::Object, StageError> {
        let o = &self.task.objects()[task_object];
        let feature = |name: &str| {
            o.features
                .iter()
                .find(|(v, _)| v == name)
                .map(|(_, s)| s.as_str())
        };
        let shape = feature("Shape").and_then(robotworld::Shape::from_name);
        let size = feature("Size").and_then(robotworld::Size::from_name);
        let (Some(shape), Some(size)) = (shape, size) else {
            return Err(StageError::new(format!(
                "task object `{}` needs features Shape (circle, box) and Size (small, medium, big) to be simulated; it has {:?}",
                o.name, o.features
            )));
        };
        let candidates: Vec<&robotworld::world::Object> = self
            .world
            .objects
            .iter()
            .filter(|w| w.shape == shape && w.size == size)
            .collect();
        if candidates.is_empty() {
            return Err(StageError::new(format!(
                "the world has no {} {} object for task object `{}`; add one to world.yaml",
                size.name(),
                shape.name(),
                o.name
            )));
        }
        let total: f64 = candidates.iter().map(|c| c.weight).sum();
        if total <= 0.0 {
            return Ok(candidates[0]);
        }
        let mut u = rng.random::<f64>() * total;
        for c in &candidates {
            if u < c.weight {
                return Ok(c);
            }
            u -= c.weight;
        }
        Ok(candidates[candidates.len() - 1])
    }

    /// The demonstrator performs action `a` on object `o` as the viewpoint distorts it:
    /// the effects and object the robot perceives, and the task action it recognises with
    /// its posterior (none when the recognised primitive has no task action on the slot).
    fn perceive(
        &self,
        o: usize,
        a: usize,
        rng_demo: &mut ChaCha8Rng,
    ) -> Result<(PerceivedEffects, Option<Recognised>), StageError> {
        let action = &self.task.actions()[a];
        let network_action = self.mapper.network_action(a).ok_or_else(|| {
            StageError::new(format!(
                "task action `{}` has no primitive the network knows",
                action.name
            ))
        })?;
        let primitive =
            robotworld::Action::from_name(&self.aff.states(self.aff.action)[network_action])
                .ok_or_else(|| {
                    StageError::new(format!(
                        "the simulator has no primitive `{}`",
                        self.aff.states(self.aff.action)[network_action]
                    ))
                })?;
        let wobj = self.world_object(o, rng_demo)?;
        let seen = self
            .viewpoint
            .demonstrate(self.world, primitive, wobj, rng_demo)
            .map_err(|e| StageError::new(format!("simulating the demonstrator: {e}")))?;
        let effects = self.states.discretize(self.clusters, &seen);
        let obj = object_states(self.aff, wobj.colour, wobj.shape, wobj.size)?;
        let posterior = match self.evidence {
            RecognitionEvidence::Effects => self.aff.action_posterior(&effects, None)?,
            RecognitionEvidence::EffectsAndObject => {
                self.aff.action_posterior(&effects, Some(obj.map(Some)))?
            }
        };
        let mut perceived = PerceivedEffects::default();
        for (k, f) in OBJECT_FEATURES.iter().enumerate() {
            perceived.object.insert(
                f.to_string(),
                self.aff.states(self.aff.features[k])[obj[k]].clone(),
            );
        }
        for p in Perception::ALL {
            perceived
                .continuous
                .insert(p.name().to_string(), seen.get(p));
            let v = self.aff.effects[p.index()];
            perceived.discrete.insert(
                EFFECTS[p.index()].to_string(),
                self.aff.states(v)[effects[p.index()]].clone(),
            );
        }
        let recognised = self.mapper.recognise(&posterior, action.slot);
        Ok((perceived, recognised))
    }

    /// One episode from `start`: up to `max_steps` steps, each an action of the state's
    /// optimal set drawn from the policy stream, until a state without one.
    fn episode(
        &self,
        sets: &ActionSets,
        episode: u32,
        start: usize,
        max_steps: usize,
        streams: &mut Streams,
    ) -> Result<Vec<RecordedStep>, StageError> {
        let mut steps = Vec::new();
        let mut x = start;
        for k in 0..max_steps {
            let Some(set) = sets.sets[x].as_ref().filter(|s| !s.is_empty()) else {
                break;
            };
            let a = set[streams.policy.random_range(0..set.len())];
            let step = self.step(episode, k as u32, x, a, streams)?;
            x = step
                .record
                .transition
                .as_ref()
                .and_then(|t| self.task.parse_state(&t.next_state))
                .unwrap_or(x);
            steps.push(step);
        }
        Ok(steps)
    }

    /// The demonstrator performs action `a` in state `x`: what the robot perceives and
    /// recognises (when the action touches an object), and where the world goes.
    fn step(
        &self,
        episode: u32,
        step: u32,
        x: usize,
        a: usize,
        streams: &mut Streams,
    ) -> Result<RecordedStep, StageError> {
        let task = self.task;
        let action = &task.actions()[a];
        let state = task.state_name(x);
        let mut record = DemoStep {
            episode,
            step,
            state: state.clone(),
            action: action.name.clone(),
            ..DemoStep::default()
        };
        let object = task.state_slots(x).map(|s| s[action.slot]);
        let mut pair = None;
        if let Some(o) = object.filter(|&o| o != task.empty_object()) {
            let (perceived, recognised) = self.perceive(o, a, &mut streams.demonstrator)?;
            record.effects = Some(perceived);
            if let Some((recognised, post)) = recognised {
                record.recognition = Some(RecognitionRecord {
                    action: task.actions()[recognised].name.clone(),
                    posterior: post
                        .iter()
                        .map(|&(t, q)| (task.actions()[t].name.clone(), q))
                        .collect(),
                });
                pair = Some(NamedPair {
                    state: state.clone(),
                    action: task.actions()[recognised].name.clone(),
                    demonstrated: Some(action.name.clone()),
                });
            }
        }
        let next = taskmodel::sample_true_step(task, &self.outcomes, x, a, &mut streams.world);
        let outcome =
            if x == task.invalid_state() || object.is_none_or(|o| o == task.empty_object()) {
                None
            } else {
                SlotOutcome::ALL
                    .into_iter()
                    .find(|&o| taskmodel::successor(task, x, a, o) == next)
                    .map(|o| o.name().to_string())
            };
        record.transition = Some(Transition {
            next_state: task.state_name(next),
            outcome,
        });
        Ok(RecordedStep { record, pair })
    }
}

fn summary(p: &RecordParams, steps: &[RecordedStep], pairs: &StateActionPairs) -> String {
    let wrong = pairs.recognition_errors();
    let mut s = format!(
        "# Recorded demonstrations\n\nPolicy `{}`, {} pass(es) and {} episode(s): {} steps, {} recognised pairs, {} recognition error(s) ({}). Recognition from {}.\n\n",
        p.policy,
        p.passes,
        p.episodes,
        steps.len(),
        pairs.pairs.len(),
        wrong,
        if pairs.pairs.is_empty() {
            "–".to_string()
        } else {
            format!(
                "{} %",
                figures::format_fixed(100.0 * wrong as f64 / pairs.pairs.len() as f64, 1)
            )
        },
        p.evidence.label()
    );
    s.push_str("| episode | step | state | demonstrated | perceived effects | recognised (P) | next state |\n|---:|---:|---|---|---|---|---|\n");
    for st in steps.iter().take(200) {
        let r = &st.record;
        let effects = r.effects.as_ref().map_or("–".to_string(), |e| {
            EFFECTS
                .iter()
                .map(|k| e.discrete.get(*k).cloned().unwrap_or_default())
                .collect::<Vec<_>>()
                .join(", ")
        });
        let rec = r.recognition.as_ref().map_or("–".to_string(), |rc| {
            let q = rc
                .posterior
                .iter()
                .find(|(a, _)| *a == rc.action)
                .map_or(0.0, |x| x.1);
            let mark = if rc.action != r.action {
                " **✗**"
            } else {
                ""
            };
            format!("{} ({}){mark}", rc.action, figures::format_fixed(q, 2))
        });
        let next = r
            .transition
            .as_ref()
            .map_or("–".to_string(), |t| match &t.outcome {
                Some(o) => format!("{} ({o})", t.next_state),
                None => t.next_state.clone(),
            });
        s.push_str(&format!(
            "| {} | {} | {} | {} | {effects} | {rec} | {next} |\n",
            r.episode, r.step, r.state, r.action
        ));
    }
    if steps.len() > 200 {
        s.push_str(&format!(
            "\n({} more steps in the MCAP file.)\n",
            steps.len() - 200
        ));
    }
    s
}

/// Which action an imported step contributes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImportAction {
    /// The recorded recognition if the file has one; else recognised from the step's effects
    /// when a network is connected and the step has effects; else the demonstrated action.
    #[default]
    Auto,
    /// The recognition recorded in the file (an error where it is missing).
    Recorded,
    /// Recognised with the connected network from the step's effects.
    Recognise,
    /// The demonstrated action as written (perfect recognition).
    Demonstrated,
}

/// The file form of imported demonstrations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DemoFormat {
    /// MCAP by its magic bytes, CSV by a `.csv` source name, else YAML.
    #[default]
    Auto,
    Mcap,
    Yaml,
    Csv,
}

/// Params of `import_demonstrations`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportDemoParams {
    #[serde(default)]
    pub format: DemoFormat,
    #[serde(default)]
    pub action: ImportAction,
    /// Evidence when recognising (default effects_and_object).
    #[serde(default = "default_evidence")]
    pub evidence: RecognitionEvidence,
}

/// The stage kind.
pub struct ImportDemonstrations;

impl Stage for ImportDemonstrations {
    type Params = ImportDemoParams;
    const NAME: &'static str = "import_demonstrations";
    const VERSION: u32 = 1;
    const DOC: &'static str =
        "a user's recorded demonstrations (MCAP, YAML or CSV) as recognised state-action pairs";
    const INPUTS: &'static [InputSpec] = &[
        InputSpec::one(
            "demonstrations",
            "demonstrations: MCAP from record_demonstrations, or archive's YAML/CSV forms",
        ),
        TASK_INPUT,
        InputSpec::optional(
            "network",
            "affordance network, to recognise actions from recorded effects",
        ),
        InputSpec::optional(
            "clusters",
            "cluster model, to discretize continuous effects that have no discrete form",
        ),
    ];
    const OUTPUTS: &'static [OutputSpec] = &[PAIRS_OUTPUT];

    fn run(&self, p: ImportDemoParams, ctx: &mut StageContext<'_>) -> Result<(), StageError> {
        let task = read_task(ctx, "task")?;
        let (source, demos) = load_demonstrations(ctx, p.format)?;
        let net = if ctx.has_input("network") {
            Some(read_network(ctx, "network")?)
        } else {
            None
        };
        let clusters = if ctx.has_input("clusters") {
            Some(read_clusters(ctx, "clusters")?)
        } else {
            None
        };
        let aff = net.as_ref().map(Affordances::new).transpose()?;
        let mapper = aff
            .as_ref()
            .map(|a| ActionMapper::new(&task, a))
            .transpose()?;
        let states = match (&aff, &clusters) {
            (Some(a), Some(c)) => Some(EffectStates::new(a, c)?),
            _ => None,
        };
        let importer = Importer {
            task: &task,
            recogniser: aff.as_ref().zip(mapper.as_ref()),
            states: states.as_ref(),
            clusters: clusters.as_ref(),
            params: &p,
        };
        let pairs = demos
            .steps
            .iter()
            .enumerate()
            .map(|(i, step)| importer.pair(step, &source, i))
            .collect::<Result<Vec<_>, _>>()?;
        let out = StateActionPairs {
            task: task.name().to_string(),
            pairs,
        };
        ctx.metric("pairs", out.pairs.len() as f64);
        ctx.metric("recognition_errors", out.recognition_errors() as f64);
        ctx.output_json("pairs", &out)
    }
}

/// The `demonstrations` input in `format`, and the name it comes by.
fn load_demonstrations(
    ctx: &StageContext<'_>,
    format: DemoFormat,
) -> Result<(String, Demonstrations), StageError> {
    let source = ctx
        .input_source("demonstrations")
        .unwrap_or("demonstrations")
        .to_string();
    let bytes = ctx.input("demonstrations")?;
    let name_for_format = match format {
        DemoFormat::Auto => source.clone(),
        DemoFormat::Csv => format!("{source}.csv"),
        DemoFormat::Yaml | DemoFormat::Mcap => format!("{source}.yaml"),
    };
    if format == DemoFormat::Mcap && !bytes.starts_with(b"\x89MCAP0\r\n") {
        return Err(ctx.input_error(
            "demonstrations",
            "param `format` is mcap but the file does not start with the MCAP magic",
        ));
    }
    let demos = archive::load_demonstrations(bytes, &name_for_format)
        .map_err(|e| ctx.input_error("demonstrations", e))?;
    Ok((source, demos))
}

/// What turns an imported step into a pair: the task, and the network that recognises
/// actions from recorded effects (with the cluster model for continuous ones) when given.
struct Importer<'a> {
    task: &'a Task,
    recogniser: Option<(&'a Affordances<'a>, &'a ActionMapper<'a>)>,
    states: Option<&'a EffectStates>,
    clusters: Option<&'a ClusterModel>,
    params: &'a ImportDemoParams,
}

impl Importer<'_> {
    /// Step `i` of the file `source` as a pair: its state, the action `params.action` says
    /// (demonstrated, recorded or recognised), the demonstrated one beside.
    fn pair(&self, step: &DemoStep, source: &str, i: usize) -> Result<NamedPair, StageError> {
        let task = self.task;
        let at = |m: String| {
            StageError::new(format!(
                "{source}, step {i} (state {}, action {}): {m}",
                step.state, step.action
            ))
        };
        let x = task.parse_state(&step.state).ok_or_else(|| {
            at(format!(
                "unknown state; expected {}",
                task.state_name_hint()
            ))
        })?;
        let a = task.action_index(&step.action).ok_or_else(|| {
            at(format!(
                "unknown action; the task's actions are {}",
                task.action_names().join(", ")
            ))
        })?;
        let recorded = step.recognition.as_ref().map(|r| r.action.clone());
        let recognise = || self.recognise(step, x, a, &at);
        let action = match self.params.action {
            ImportAction::Demonstrated => step.action.clone(),
            ImportAction::Recorded => recorded.ok_or_else(|| at("the file records no recognition for this step; use `action: recognise` or `demonstrated`".into()))?,
            ImportAction::Recognise => recognise()?.ok_or_else(|| {
                at(if self.recogniser.is_none() {
                    "`action: recognise` needs the `network` input".into()
                } else {
                    "the step has no usable effects (discrete, or continuous with the `clusters` input)".into()
                })
            })?,
            ImportAction::Auto => match recorded {
                Some(r) => r,
                None => recognise()?.unwrap_or_else(|| step.action.clone()),
            },
        };
        if task.action_index(&action).is_none() {
            return Err(at(format!(
                "recognised action `{action}` is not an action of the task"
            )));
        }
        Ok(NamedPair {
            state: step.state.clone(),
            action,
            demonstrated: Some(step.action.clone()),
        })
    }

    /// The task action the network recognises from the step's recorded effects (action `a`
    /// in state `x`), `None` without a network or usable effects; `at` places an error in
    /// the file.
    fn recognise(
        &self,
        step: &DemoStep,
        x: usize,
        a: usize,
        at: &dyn Fn(String) -> StageError,
    ) -> Result<Option<String>, StageError> {
        let task = self.task;
        let Some((aff, mapper)) = self.recogniser else {
            return Ok(None);
        };
        let Some(effects) = &step.effects else {
            return Ok(None);
        };
        let Some(e) = step_effects(aff, self.states, self.clusters, effects).map_err(at)? else {
            return Ok(None);
        };
        let object = step_object(aff, task, x, a, effects).map_err(at)?;
        let post = match self.params.evidence {
            RecognitionEvidence::Effects => aff.action_posterior(&e, None)?,
            RecognitionEvidence::EffectsAndObject => aff.action_posterior(&e, Some(object))?,
        };
        Ok(mapper
            .recognise(&post, task.actions()[a].slot)
            .map(|(t, _)| task.actions()[t].name.clone()))
    }
}

/// The step's effects as network states: discrete names when all four are given, else the
/// continuous values through the cluster model.
fn step_effects(
    aff: &Affordances<'_>,
    states: Option<&EffectStates>,
    clusters: Option<&ClusterModel>,
    e: &PerceivedEffects,
) -> Result<Option<[usize; 4]>, String> {
    if EFFECTS.iter().all(|k| e.discrete.contains_key(*k)) {
        let mut out = [0; 4];
        for (k, name) in EFFECTS.iter().enumerate() {
            out[k] = aff
                .state(aff.effects[k], &e.discrete[*name], " (discrete effect)")
                .map_err(|x| x.to_string())?;
        }
        return Ok(Some(out));
    }
    if let (Some(states), Some(clusters)) = (states, clusters)
        && EFFECTS.iter().all(|k| e.continuous.contains_key(*k))
    {
        let mut fx = robotworld::Effects {
            obj_vel: 0.0,
            obj_hand_vel: 0.0,
            hand_vel: 0.0,
            contact: 0.0,
        };
        for p in Perception::ALL {
            fx.set(p, e.continuous[p.name()]);
        }
        return Ok(Some(states.discretize(clusters, &fx)));
    }
    Ok(None)
}

/// The object evidence of a step: the features the file gives, else the task object's in the
/// acted-on slot.
fn step_object(
    aff: &Affordances<'_>,
    task: &Task,
    x: usize,
    a: usize,
    e: &PerceivedEffects,
) -> Result<[Option<usize>; 3], String> {
    let slot_object = task
        .state_slots(x)
        .map(|s| &task.objects()[s[task.actions()[a].slot]]);
    let mut out = [None; 3];
    for (k, f) in OBJECT_FEATURES.iter().enumerate() {
        let given = e.object.get(*f).map(String::as_str).or_else(|| {
            slot_object.and_then(|o| {
                o.features
                    .iter()
                    .find(|(v, _)| v == f)
                    .map(|(_, s)| s.as_str())
            })
        });
        if let Some(s) = given {
            out[k] = Some(
                aff.state(aff.features[k], s, " (object feature)")
                    .map_err(|x| x.to_string())?,
            );
        }
    }
    Ok(out)
}
