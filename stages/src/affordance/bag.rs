//! ROS 2 bags as the input of `import_demonstrations` and `import_trials` (issue 24): the
//! `bag` input (a rosbag2 directory given as its `metadata.yaml` and MCAP files, or one
//! `.mcap`) and the `ros2:` param that declares which topic and message field is the state,
//! the action, an object feature or an effect. The bag is read as a table by
//! `archive::read_bag_rows` (row `k` = the `k`-th message of every mapped topic, in log time
//! order); this module only turns the declared mapping into columns and the cells into the
//! stages' own records, with errors that name the topic, the field and the message.

use std::collections::BTreeMap;

use archive::{BagCell, BagColumn, BagFile, DemoStep, Demonstrations, PerceivedEffects};
use bayesnet::Variable;
use engine::{InputSpec, ParamError, StageContext, StageError};
use robotworld::{ClusterModel, Perception};
use serde::Deserialize;

use super::common::{ACTION, EFFECTS, OBJECT_FEATURES};

/// The `bag` input of both import kinds.
pub(crate) const BAG_INPUT: InputSpec = InputSpec::optional_many(
    "bag",
    "a ROS 2 bag: its metadata.yaml and MCAP files, or one .mcap (with the `ros2` param)",
);

/// One mapped field: a topic, and a dotted path into its messages (default `data`, the
/// field of `std_msgs/msg/String`; e.g. `twist.linear.x` of `geometry_msgs/msg/TwistStamped`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldMap {
    pub topic: String,
    #[serde(default = "default_field")]
    pub field: String,
}

fn default_field() -> String {
    "data".to_string()
}

/// `import_demonstrations`'s `ros2:` param: the state and action fields (strings, the task's
/// names), and optionally object features (strings) and effects (numbers for continuous
/// perceptions, strings for discrete states), by variable name.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoBagMapping {
    pub state: FieldMap,
    pub action: FieldMap,
    #[serde(default)]
    pub object: BTreeMap<String, FieldMap>,
    #[serde(default)]
    pub effects: BTreeMap<String, FieldMap>,
}

/// `import_trials`'s `ros2:` param: the trial's action, its three object features and its
/// four effects (each a number, discretized with the `clusters` input, or a state name).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialBagMapping {
    pub action: FieldMap,
    pub object: BTreeMap<String, FieldMap>,
    pub effects: BTreeMap<String, FieldMap>,
}

/// Param errors for feature and effect keys that are not the network's variables, and (when
/// `all`) for the ones missing.
pub(crate) fn check_keys(
    path: &str,
    object: &BTreeMap<String, FieldMap>,
    effects: &BTreeMap<String, FieldMap>,
    all: bool,
) -> Vec<ParamError> {
    let mut out = Vec::new();
    for (what, given, names) in [
        ("object", object, &OBJECT_FEATURES[..]),
        ("effects", effects, &EFFECTS[..]),
    ] {
        for k in given.keys().filter(|k| !names.contains(&k.as_str())) {
            out.push(ParamError::new(
                format!("{path}.{what}.{k}"),
                format!("not one of {}", names.join(", ")),
            ));
        }
        let missing: Vec<&str> = names
            .iter()
            .copied()
            .filter(|n| !given.contains_key(*n))
            .collect();
        if all && !missing.is_empty() {
            out.push(ParamError::new(
                format!("{path}.{what}"),
                format!("a trial needs them all; missing {}", missing.join(", ")),
            ));
        }
    }
    out
}

/// [`check_keys`] at run time (the planner checks params before, a direct run may not).
fn keys_checked(
    object: &BTreeMap<String, FieldMap>,
    effects: &BTreeMap<String, FieldMap>,
    all: bool,
) -> Result<(), StageError> {
    match check_keys("ros2", object, effects, all).first() {
        None => Ok(()),
        Some(e) => Err(StageError::new(format!("bad params: {e}"))),
    }
}

/// What is wrong when a stage has not exactly one source: its `file` input, or a `bag` with
/// the `ros2` mapping (which says what `maps` are).
pub(crate) fn one_source(bag: bool, mapped: bool, file: &str, maps: &str) -> String {
    match (bag, mapped) {
        (true, false) => {
            format!("the `bag` input needs the `ros2` param: which topic and field is {maps}")
        }
        (false, true) => "the `ros2` param maps a ROS 2 bag: connect the `bag` input".into(),
        _ => {
            format!("connect either {file} or `bag` (a ROS 2 bag with the `ros2` param), not both")
        }
    }
}

/// The `bag` input's rows for the named columns: per message index, each name's cell.
fn read_rows(
    ctx: &StageContext<'_>,
    columns: &[(&str, &FieldMap)],
) -> Result<Vec<BTreeMap<String, BagCell>>, StageError> {
    let items = ctx.inputs("bag")?;
    let names = ctx.input_names("bag");
    let source = ctx.input_source("bag").unwrap_or("bag").to_string();
    let files: Vec<BagFile> = items
        .iter()
        .enumerate()
        .map(|(i, bytes)| BagFile {
            name: names.get(i).map_or(source.as_str(), String::as_str),
            bytes,
        })
        .collect();
    let declared: Vec<BagColumn> = columns
        .iter()
        .map(|(_, f)| BagColumn {
            topic: &f.topic,
            field: &f.field,
        })
        .collect();
    let rows = archive::read_bag_rows(&files, &declared).map_err(|e| ctx.input_error("bag", e))?;
    if rows.is_empty() {
        return Err(ctx.input_error("bag", "the mapped topics hold no messages"));
    }
    Ok(rows
        .into_iter()
        .map(|row| {
            columns
                .iter()
                .map(|(n, _)| n.to_string())
                .zip(row)
                .collect()
        })
        .collect())
}

fn cell_error<'c>(ctx: &'c StageContext<'_>) -> impl Fn(archive::ArchiveError) -> StageError + 'c {
    move |e| ctx.input_error("bag", e)
}

/// The bag's demonstration steps: step `k` from message `k` of every mapped topic.
pub(crate) fn bag_demonstrations(
    ctx: &StageContext<'_>,
    map: &DemoBagMapping,
) -> Result<Demonstrations, StageError> {
    keys_checked(&map.object, &map.effects, false)?;
    let mut columns = vec![("state", &map.state), ("action", &map.action)];
    columns.extend(map.object.iter().map(|(k, f)| (k.as_str(), f)));
    columns.extend(map.effects.iter().map(|(k, f)| (k.as_str(), f)));
    let rows = read_rows(ctx, &columns)?;
    let err = cell_error(ctx);
    let mut steps = Vec::with_capacity(rows.len());
    for (k, row) in rows.iter().enumerate() {
        let mut effects = PerceivedEffects::default();
        for name in map.object.keys() {
            effects
                .object
                .insert(name.clone(), row[name].text().map_err(&err)?);
        }
        for name in map.effects.keys() {
            let c = &row[name];
            if let archive::ros2::Value::String(s) = &c.value {
                effects.discrete.insert(name.clone(), s.clone());
            } else {
                effects
                    .continuous
                    .insert(name.clone(), c.number().map_err(&err)?);
            }
        }
        let mapped = !(map.object.is_empty() && map.effects.is_empty());
        steps.push(DemoStep {
            episode: 0,
            step: u32::try_from(k).unwrap_or(u32::MAX),
            state: row["state"].text().map_err(&err)?,
            action: row["action"].text().map_err(&err)?,
            effects: mapped.then_some(effects),
            recognition: None,
            transition: None,
        });
    }
    Ok(Demonstrations {
        info: BTreeMap::new(),
        steps,
    })
}

/// The bag's trials as a Baltazar table (`Exp` numbered from 1) over `variables`: each cell
/// a state of its variable, a continuous effect discretized with `clusters`.
pub(crate) fn bag_trials_table(
    ctx: &StageContext<'_>,
    map: &TrialBagMapping,
    variables: &[Variable],
    clusters: Option<&ClusterModel>,
) -> Result<String, StageError> {
    keys_checked(&map.object, &map.effects, true)?;
    let mut columns = vec![(ACTION, &map.action)];
    columns.extend(map.object.iter().map(|(k, f)| (k.as_str(), f)));
    columns.extend(map.effects.iter().map(|(k, f)| (k.as_str(), f)));
    let rows = read_rows(ctx, &columns)?;
    let err = cell_error(ctx);
    let mut out = String::from("Exp");
    for (name, _) in &columns {
        out.push('\t');
        out.push_str(name);
    }
    out.push('\n');
    for (k, row) in rows.iter().enumerate() {
        out.push_str(&(k + 1).to_string());
        for (name, _) in &columns {
            let c = &row[*name];
            let state = trial_state(c, name, variables, clusters).map_err(&err)?;
            out.push('\t');
            out.push_str(&state);
        }
        out.push('\n');
    }
    Ok(out)
}

/// One cell as a state of its variable: a declared state name, or for an effect a number
/// through the cluster model.
fn trial_state(
    c: &BagCell,
    name: &str,
    variables: &[Variable],
    clusters: Option<&ClusterModel>,
) -> Result<String, archive::ArchiveError> {
    let Some(var) = variables.iter().find(|v| v.name == name) else {
        return Err(c.error(format!("{name} is not a variable of the trial table")));
    };
    let state = match (&c.value, Perception::ALL.iter().find(|p| p.name() == name)) {
        (archive::ros2::Value::String(s), _) => s.clone(),
        (_, Some(p)) => {
            let x = c.number()?;
            let Some(model) = clusters else {
                return Err(c.error(format!(
                    "{name} is the number {x}; continuous effects need the `clusters` input \
                     (discretize's cluster model), or map a field holding the state name"
                )));
            };
            let spec = model.spec();
            let i = model.assign_value(*p, x);
            spec.states(*p).get(i).cloned().unwrap_or_default()
        }
        (_, None) => c.text()?,
    };
    if var.states.contains(&state) {
        Ok(state)
    } else {
        Err(c.error(format!(
            "'{state}' is not a state of {name} ({})",
            var.states.join(", ")
        )))
    }
}
