//! Validation: from the parsed task file to a [`Task`], in the order the file declares things
//! (name, slots, network vocabulary, objects, invalid state, primitives, actions, outcome
//! rules, equalities, quirks). Every check names the field path and, when known, the line it
//! is about. The order of the checks fixes which error a user sees first, so each step runs
//! its checks in the order they were always run.

use std::collections::BTreeMap;

use serde_saphyr::{Location, Spanned};

use super::TaskError;
use super::file::{
    ActionFile, CaseFile, EntryFile, EqualityFile, NetworkFile, ObjectFile, OneOrMany,
    OutcomeRuleFile, PrimitiveFile, QuirkFile, TaskFile,
};
use super::model::{
    EffectCase, Equality, EqualityKind, NetworkVocabulary, OutcomeMapping, OutcomeRule, Primitive,
    Quirk, Task, TaskAction, TaskObject, TransitionEntry,
};
use crate::outcome::{OutcomeDist, SlotOutcome};

/// Tolerance for declared probabilities summing to 1.
const SUM_TOLERANCE: f64 = 1e-9;

/// Marks an (object, primitive) pair of `Task::rule_of` that no rule covers (yet).
const NO_RULE: usize = usize::MAX;

fn line_of(loc: &Location) -> Option<u64> {
    match loc.line() {
        0 => None,
        l => Some(l),
    }
}

/// Validation context: the file name for error messages.
pub(super) struct Ctx<'a> {
    pub(super) file: &'a str,
}

impl Ctx<'_> {
    fn err(
        &self,
        line: Option<u64>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> TaskError {
        TaskError::Invalid {
            file: self.file.to_string(),
            line,
            field: field.into(),
            message: message.into(),
        }
    }

    fn at<T>(
        &self,
        s: &Spanned<T>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> TaskError {
        self.err(line_of(&s.referenced), field, message)
    }

    /// The index of `value` among the declared `names` of a `kind` (slot, object, ...), or
    /// the "unknown" error listing them, at `at`'s line.
    fn lookup_at<T>(
        &self,
        names: &[String],
        kind: &str,
        value: &str,
        at: &Spanned<T>,
        field: impl Into<String>,
    ) -> Result<usize, TaskError> {
        find(names, value).ok_or_else(|| {
            self.at(
                at,
                field,
                format!("unknown {kind} `{value}`; declared: {}", list(names)),
            )
        })
    }

    /// [`Ctx::lookup_at`] for a name at its own line.
    fn lookup(
        &self,
        names: &[String],
        kind: &str,
        name: &Spanned<String>,
        field: impl Into<String>,
    ) -> Result<usize, TaskError> {
        self.lookup_at(names, kind, &name.value, name, field)
    }
}

fn list(names: &[String]) -> String {
    names.join(", ")
}

fn find(names: &[String], wanted: &str) -> Option<usize> {
    names.iter().position(|n| n == wanted)
}

fn check_name(ctx: &Ctx, s: &Spanned<String>, field: &str) -> Result<(), TaskError> {
    let v = &s.value;
    if v.trim().is_empty() || v.trim() != v || v.contains([',', '(', ')']) {
        return Err(ctx.at(
            s,
            field,
            format!("`{v}` is not a valid name: names are non-empty, have no surrounding spaces and contain none of `,()`"),
        ));
    }
    Ok(())
}

/// Free-text names (equalities, quirks) only need to be non-empty.
fn check_name_free(ctx: &Ctx, s: &Spanned<String>, field: &str) -> Result<(), TaskError> {
    if s.value.trim().is_empty() {
        return Err(ctx.at(s, field, "give a non-empty name"));
    }
    Ok(())
}

fn check_unique(ctx: &Ctx, items: &[&Spanned<String>], field: &str) -> Result<(), TaskError> {
    for (i, a) in items.iter().enumerate() {
        if let Some(b) = items[..i].iter().find(|b| b.value == a.value) {
            return Err(ctx.at(
                a,
                format!("{field}[{i}]"),
                format!(
                    "`{}` is declared twice (first at line {})",
                    a.value,
                    b.referenced.line()
                ),
            ));
        }
    }
    Ok(())
}

fn check_dist(ctx: &Ctx, d: &Spanned<OutcomeDist>, field: &str) -> Result<(), TaskError> {
    let v = &d.value;
    for o in SlotOutcome::ALL {
        let p = v.get(o);
        if !(p.is_finite() && (0.0..=1.0).contains(&p)) {
            return Err(ctx.at(
                d,
                format!("{field}.{o}"),
                format!("{p} is not a probability in [0, 1]"),
            ));
        }
    }
    if (v.total() - 1.0).abs() > SUM_TOLERANCE {
        return Err(ctx.at(
            d,
            field,
            format!("removed + same + invalid = {} but must be 1", v.total()),
        ));
    }
    Ok(())
}

fn names_of<T>(items: &[T], name: impl Fn(&T) -> &String) -> Vec<String> {
    items.iter().map(|i| name(i).clone()).collect()
}

/// Validates a whole task file.
pub(super) fn task(raw: TaskFile, ctx: &Ctx) -> Result<Task, TaskError> {
    if raw.name.trim().is_empty() {
        return Err(ctx.err(None, "name", "the task needs a non-empty name"));
    }
    let slots = validate_slots(ctx, &raw.slots)?;
    let network = validate_network(ctx, &raw.network)?;
    let (objects, empty_object) =
        validate_objects(ctx, &raw.objects, &raw.invalid_state, &network)?;
    check_name(ctx, &raw.invalid_state, "invalid_state")?;
    let primitives = validate_primitives(ctx, &raw.primitives, &network)?;
    let actions = validate_actions(ctx, &raw.actions, &primitives, &slots)?;
    let (outcome_rules, rule_of) = RuleTable::validate(
        ctx,
        &raw.outcomes,
        &objects,
        empty_object,
        &primitives,
        &network,
    )?;
    let mut task = Task {
        name: raw.name.clone(),
        description: raw.description.clone(),
        source: raw.source.clone(),
        slots,
        objects,
        empty_object,
        invalid_state: raw.invalid_state.value.clone(),
        network,
        primitives,
        actions,
        outcome_rules,
        rule_of,
        equalities: Vec::new(),
        quirks: Vec::new(),
    };
    // Equalities and quirks name states and actions, hence the partly built task.
    task.equalities = equalities(ctx, &task, &raw.equalities, "equalities", &[])?;
    task.quirks = raw
        .quirks
        .iter()
        .enumerate()
        .map(|(i, q)| validate_quirk(ctx, &task, i, q))
        .collect::<Result<_, _>>()?;
    Ok(task)
}

fn validate_slots(ctx: &Ctx, raw: &[Spanned<String>]) -> Result<Vec<String>, TaskError> {
    if raw.is_empty() {
        return Err(ctx.err(None, "slots", "declare at least one slot"));
    }
    for (i, s) in raw.iter().enumerate() {
        check_name(ctx, s, &format!("slots[{i}]"))?;
    }
    check_unique(ctx, &raw.iter().collect::<Vec<_>>(), "slots")?;
    Ok(raw.iter().map(|s| s.value.clone()).collect())
}

// ---------------------------------------------------------------------------------------
// Network vocabulary and objects.
// ---------------------------------------------------------------------------------------

fn validate_network(ctx: &Ctx, raw: &NetworkFile) -> Result<NetworkVocabulary, TaskError> {
    let states = raw.states.clone();
    check_state_lists(ctx, &states)?;
    variable_states(
        ctx,
        &states,
        &raw.action_variable.value,
        &raw.action_variable,
        "network.action_variable",
    )?;
    if raw.effects.is_empty() {
        return Err(ctx.err(None, "network.effects", "list at least one effect variable"));
    }
    for (i, e) in raw.effects.iter().enumerate() {
        variable_states(ctx, &states, &e.value, e, &format!("network.effects[{i}]"))?;
        if e.value == raw.action_variable.value {
            return Err(ctx.at(
                e,
                format!("network.effects[{i}]"),
                "the action variable cannot be an effect",
            ));
        }
    }
    check_unique(
        ctx,
        &raw.effects.iter().collect::<Vec<_>>(),
        "network.effects",
    )?;
    Ok(NetworkVocabulary {
        action_variable: raw.action_variable.value.clone(),
        effects: raw.effects.iter().map(|e| e.value.clone()).collect(),
        states,
    })
}

/// Every declared variable has at least one state and no state twice.
fn check_state_lists(ctx: &Ctx, states: &BTreeMap<String, Vec<String>>) -> Result<(), TaskError> {
    for (var, values) in states {
        if values.is_empty() {
            return Err(ctx.err(
                None,
                format!("network.states.{var}"),
                "a variable needs at least one state",
            ));
        }
        for (i, v) in values.iter().enumerate() {
            if values[..i].contains(v) {
                return Err(ctx.err(
                    None,
                    format!("network.states.{var}"),
                    format!("state `{v}` is listed twice"),
                ));
            }
        }
    }
    Ok(())
}

/// The declared states of network variable `var`, or the error at `at`'s line.
fn variable_states<'s>(
    ctx: &Ctx,
    states: &'s BTreeMap<String, Vec<String>>,
    var: &str,
    at: &Spanned<String>,
    field: &str,
) -> Result<&'s Vec<String>, TaskError> {
    states.get(var).ok_or_else(|| {
        let known: Vec<String> = states.keys().cloned().collect();
        ctx.at(
            at,
            field,
            format!(
                "network variable `{var}` has no states in `network.states`; declared variables: {}",
                list(&known)
            ),
        )
    })
}

/// The objects with the index of the empty one.
fn validate_objects(
    ctx: &Ctx,
    raw: &[ObjectFile],
    invalid_state: &Spanned<String>,
    network: &NetworkVocabulary,
) -> Result<(Vec<TaskObject>, usize), TaskError> {
    if raw.len() < 2 {
        return Err(ctx.err(
            None,
            "objects",
            "declare the empty object and at least one real object",
        ));
    }
    for (i, o) in raw.iter().enumerate() {
        check_name(ctx, &o.name, &format!("objects[{i}].name"))?;
        if o.name.value == invalid_state.value {
            return Err(ctx.at(
                &o.name,
                format!("objects[{i}].name"),
                "an object cannot share the invalid state's name",
            ));
        }
    }
    check_unique(
        ctx,
        &raw.iter().map(|o| &o.name).collect::<Vec<_>>(),
        "objects",
    )?;
    let empty_object = the_empty_object(ctx, raw)?;
    let objects = raw
        .iter()
        .enumerate()
        .map(|(i, o)| validate_object(ctx, i, o, network))
        .collect::<Result<_, _>>()?;
    Ok((objects, empty_object))
}

fn the_empty_object(ctx: &Ctx, raw: &[ObjectFile]) -> Result<usize, TaskError> {
    let empties: Vec<usize> = (0..raw.len()).filter(|&i| raw[i].empty).collect();
    match empties.as_slice() {
        [e] => Ok(*e),
        [] => Err(ctx.err(
            None,
            "objects",
            "mark exactly one object `empty: true` (the empty slot)",
        )),
        [_, second, ..] => Err(ctx.at(
            &raw[*second].name,
            format!("objects[{second}].empty"),
            "only one object can be the empty slot",
        )),
    }
}

fn validate_object(
    ctx: &Ctx,
    i: usize,
    o: &ObjectFile,
    network: &NetworkVocabulary,
) -> Result<TaskObject, TaskError> {
    if o.empty && !o.features.is_empty() {
        return Err(ctx.at(
            &o.name,
            format!("objects[{i}].features"),
            "the empty slot has no features",
        ));
    }
    if !o.empty && o.features.is_empty() {
        return Err(ctx.at(
            &o.name,
            format!("objects[{i}].features"),
            "an object needs network features (e.g. `{Shape: circle, Size: big}`) to query the effect model",
        ));
    }
    let mut features = Vec::new();
    for (var, value) in &o.features {
        let field = format!("objects[{i}].features.{var}");
        let allowed = variable_states(ctx, &network.states, var, value, &field)?;
        if *var == network.action_variable || network.effects.contains(var) {
            return Err(ctx.at(
                value,
                &field,
                format!("`{var}` is the action or an effect variable, not an object feature"),
            ));
        }
        if !allowed.contains(&value.value) {
            return Err(ctx.at(
                value,
                &field,
                format!(
                    "`{}` is not a state of {var}; valid: {}",
                    value.value,
                    list(allowed)
                ),
            ));
        }
        features.push((var.clone(), value.value.clone()));
    }
    Ok(TaskObject {
        name: o.name.value.clone(),
        label: o.label.clone().unwrap_or_else(|| o.name.value.clone()),
        is_empty: o.empty,
        features,
    })
}

// ---------------------------------------------------------------------------------------
// Primitives and actions.
// ---------------------------------------------------------------------------------------

fn validate_primitives(
    ctx: &Ctx,
    raw: &[PrimitiveFile],
    network: &NetworkVocabulary,
) -> Result<Vec<Primitive>, TaskError> {
    if raw.is_empty() {
        return Err(ctx.err(None, "primitives", "declare at least one primitive"));
    }
    let action_states = &network.states[&network.action_variable];
    let mut primitives = Vec::new();
    for (i, p) in raw.iter().enumerate() {
        check_name(ctx, &p.name, &format!("primitives[{i}].name"))?;
        if !action_states.contains(&p.network_action.value) {
            return Err(ctx.at(
                &p.network_action,
                format!("primitives[{i}].network_action"),
                format!(
                    "`{}` is not a state of the action variable {}; valid: {}",
                    p.network_action.value,
                    network.action_variable,
                    list(action_states)
                ),
            ));
        }
        primitives.push(Primitive {
            name: p.name.value.clone(),
            network_action: p.network_action.value.clone(),
        });
    }
    check_unique(
        ctx,
        &raw.iter().map(|p| &p.name).collect::<Vec<_>>(),
        "primitives",
    )?;
    Ok(primitives)
}

fn validate_actions(
    ctx: &Ctx,
    raw: &[ActionFile],
    primitives: &[Primitive],
    slots: &[String],
) -> Result<Vec<TaskAction>, TaskError> {
    if raw.is_empty() {
        return Err(ctx.err(None, "actions", "declare at least one action"));
    }
    let primitive_names = names_of(primitives, |p| &p.name);
    let mut actions: Vec<TaskAction> = Vec::new();
    for (i, a) in raw.iter().enumerate() {
        check_name(ctx, &a.name, &format!("actions[{i}].name"))?;
        let primitive = ctx.lookup(
            &primitive_names,
            "primitive",
            &a.primitive,
            format!("actions[{i}].primitive"),
        )?;
        let slot = ctx.lookup(slots, "slot", &a.slot, format!("actions[{i}].slot"))?;
        if let Some(same) = actions
            .iter()
            .find(|b| b.primitive == primitive && b.slot == slot)
        {
            return Err(ctx.at(
                &a.name,
                format!("actions[{i}]"),
                format!(
                    "{} on {} is already action `{}`",
                    a.primitive.value, a.slot.value, same.name
                ),
            ));
        }
        actions.push(TaskAction {
            name: a.name.value.clone(),
            primitive,
            slot,
        });
    }
    check_unique(
        ctx,
        &raw.iter().map(|a| &a.name).collect::<Vec<_>>(),
        "actions",
    )?;
    Ok(actions)
}

// ---------------------------------------------------------------------------------------
// Outcome rules.
// ---------------------------------------------------------------------------------------

/// The outcome rules read so far and, for each (object, primitive), the rule covering it.
struct RuleTable<'a> {
    ctx: &'a Ctx<'a>,
    vocabulary: RuleVocabulary<'a>,
    rules: Vec<OutcomeRule>,
    /// `rule_of[object][primitive]` = index into `rules`, [`NO_RULE`] where none (yet).
    rule_of: Vec<Vec<usize>>,
}

/// What every rule is checked against.
struct RuleVocabulary<'a> {
    object_names: Vec<String>,
    primitive_names: Vec<String>,
    empty_object: usize,
    network: &'a NetworkVocabulary,
    /// Every combination of effect states, in query order.
    all_tuples: Vec<Vec<String>>,
}

impl<'a> RuleTable<'a> {
    /// Reads every rule, then checks that each (non-empty object, primitive) has one.
    /// Returns the rules and `rule_of`.
    fn validate(
        ctx: &'a Ctx<'a>,
        raw: &[OutcomeRuleFile],
        objects: &[TaskObject],
        empty_object: usize,
        primitives: &[Primitive],
        network: &'a NetworkVocabulary,
    ) -> Result<(Vec<OutcomeRule>, Vec<Vec<usize>>), TaskError> {
        let effect_states: Vec<Vec<String>> = network
            .effects
            .iter()
            .map(|e| network.states[e].clone())
            .collect();
        let mut table = RuleTable {
            ctx,
            vocabulary: RuleVocabulary {
                object_names: names_of(objects, |o| &o.name),
                primitive_names: names_of(primitives, |p| &p.name),
                empty_object,
                network,
                all_tuples: cartesian(&effect_states),
            },
            rules: Vec::new(),
            rule_of: vec![vec![NO_RULE; primitives.len()]; objects.len()],
        };
        for (r, rule) in raw.iter().enumerate() {
            table.add(r, rule)?;
        }
        table.check_complete(objects, primitives)?;
        Ok((table.rules, table.rule_of))
    }

    fn add(&mut self, r: usize, rule: &OutcomeRuleFile) -> Result<(), TaskError> {
        let ctx = self.ctx;
        let field = format!("outcomes[{r}]");
        let line = line_of(&rule.primitive.referenced);
        let primitive = ctx.lookup(
            &self.vocabulary.primitive_names,
            "primitive",
            &rule.primitive,
            format!("{field}.primitive"),
        )?;
        if rule.objects.is_empty() {
            return Err(ctx.at(
                &rule.primitive,
                format!("{field}.objects"),
                "list the objects this rule applies to",
            ));
        }
        let mut objects = Vec::new();
        for (k, o) in rule.objects.iter().enumerate() {
            let of = format!("{field}.objects[{k}]");
            objects.push(self.claim(&rule.primitive, primitive, line, &of, o)?);
        }
        let (mapping, possible) = match (&rule.cases, &rule.fixed) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(ctx.at(
                    &rule.primitive,
                    &field,
                    "give exactly one of `cases` (effect-based) or `fixed` (a distribution)",
                ));
            }
            (None, Some(d)) => {
                check_dist(ctx, d, &format!("{field}.fixed"))?;
                (OutcomeMapping::Fixed(d.value), d.value.support())
            }
            (Some(cases), None) => validate_cases(ctx, cases, &field, line, &self.vocabulary)?,
        };
        self.rules.push(OutcomeRule {
            primitive,
            objects,
            mapping,
            possible,
            note: rule.note.clone(),
            line,
        });
        Ok(())
    }

    /// Records that the rule being added (`self.rules.len()`, declared at `line` for
    /// `primitive_name`) covers object `o`, listed at field path `of`; returns its index.
    fn claim(
        &mut self,
        primitive_name: &Spanned<String>,
        primitive: usize,
        line: Option<u64>,
        of: &str,
        o: &Spanned<String>,
    ) -> Result<usize, TaskError> {
        let ctx = self.ctx;
        let idx = ctx.lookup(&self.vocabulary.object_names, "object", o, of)?;
        if idx == self.vocabulary.empty_object {
            return Err(ctx.at(
                o,
                of,
                "the empty slot needs no rule: acting on an empty slot leaves it unchanged",
            ));
        }
        let existing = self.rule_of[idx][primitive];
        if existing != NO_RULE {
            // `existing` is the rule being added itself when it lists the object twice.
            let first_line = self.rules.get(existing).map_or(line, |r| r.line);
            let first = first_line
                .map(|l| format!(" at line {l}"))
                .unwrap_or_default();
            return Err(ctx.at(
                o,
                of,
                format!(
                    "{} on {} already has a rule (outcomes[{existing}]{first})",
                    primitive_name.value, o.value
                ),
            ));
        }
        self.rule_of[idx][primitive] = self.rules.len();
        Ok(idx)
    }

    fn check_complete(
        &self,
        objects: &[TaskObject],
        primitives: &[Primitive],
    ) -> Result<(), TaskError> {
        let mut missing = Vec::new();
        for (o, obj) in objects.iter().enumerate() {
            if o == self.vocabulary.empty_object {
                continue;
            }
            for (p, prim) in primitives.iter().enumerate() {
                if self.rule_of[o][p] == NO_RULE {
                    missing.push(format!("{} on {}", prim.name, obj.name));
                }
            }
        }
        if !missing.is_empty() {
            return Err(self.ctx.err(
                None,
                "outcomes",
                format!("no outcome rule for: {}", missing.join(", ")),
            ));
        }
        Ok(())
    }
}

fn cartesian(domains: &[Vec<String>]) -> Vec<Vec<String>> {
    let mut out: Vec<Vec<String>> = vec![Vec::new()];
    for d in domains {
        out = out
            .into_iter()
            .flat_map(|prefix| {
                d.iter().map(move |v| {
                    let mut t = prefix.clone();
                    t.push(v.clone());
                    t
                })
            })
            .collect();
    }
    out
}

/// An effect-based mapping: each case, then whether the cases cover every effect combination
/// and each can fire.
fn validate_cases(
    ctx: &Ctx,
    cases: &[Spanned<CaseFile>],
    field: &str,
    rule_line: Option<u64>,
    vocabulary: &RuleVocabulary,
) -> Result<(OutcomeMapping, Vec<SlotOutcome>), TaskError> {
    if cases.is_empty() {
        return Err(ctx.err(
            rule_line,
            format!("{field}.cases"),
            "list at least one case",
        ));
    }
    let mut out = Vec::new();
    for (c, case) in cases.iter().enumerate() {
        let line = line_of(&case.referenced).or(rule_line);
        let last = c + 1 == cases.len();
        let cf = format!("{field}.cases[{c}]");
        out.push(validate_case(
            ctx,
            &case.value,
            &cf,
            line,
            last,
            vocabulary.network,
        )?);
    }
    check_coverage(ctx, &out, field, rule_line, vocabulary)?;
    let mut possible: Vec<SlotOutcome> = out.iter().map(|c| c.outcome).collect();
    possible.sort();
    possible.dedup();
    Ok((OutcomeMapping::Cases(out), possible))
}

/// One case at field path `cf`; `last` says whether it is the rule's last case.
fn validate_case(
    ctx: &Ctx,
    v: &CaseFile,
    cf: &str,
    line: Option<u64>,
    last: bool,
    network: &NetworkVocabulary,
) -> Result<EffectCase, TaskError> {
    let (when, outcome) = match (&v.when, v.then, v.otherwise) {
        (Some(when), Some(then), None) => (when, then),
        (None, None, Some(otherwise)) => {
            if !last {
                return Err(ctx.err(line, cf, "`otherwise` must be the last case"));
            }
            return Ok(EffectCase {
                when: Vec::new(),
                outcome: otherwise,
                line,
            });
        }
        _ => {
            return Err(ctx.err(line, cf, "a case is either `{when: {Variable: state}, then: outcome}` or `{otherwise: outcome}`; outcomes are removed, same, invalid"));
        }
    };
    if when.is_empty() {
        return Err(ctx.err(
            line,
            format!("{cf}.when"),
            "give at least one effect condition, or use `otherwise`",
        ));
    }
    let mut conds = Vec::new();
    for (var, accepted) in when {
        conds.push(case_condition(ctx, cf, line, var, accepted, network)?);
    }
    Ok(EffectCase {
        when: conds,
        outcome,
        line,
    })
}

/// One `Variable: state(s)` condition of a case: (index of the effect, accepted states).
fn case_condition(
    ctx: &Ctx,
    cf: &str,
    line: Option<u64>,
    var: &str,
    accepted: &OneOrMany,
    network: &NetworkVocabulary,
) -> Result<(usize, Vec<String>), TaskError> {
    let effects = &network.effects;
    let vi = find(effects, var).ok_or_else(|| {
        ctx.err(
            line,
            format!("{cf}.when.{var}"),
            format!(
                "`{var}` is not one of the effect variables: {}",
                list(effects)
            ),
        )
    })?;
    let accepted: Vec<String> = match accepted {
        OneOrMany::One(s) => vec![s.clone()],
        OneOrMany::Many(v) => v.clone(),
    };
    if accepted.is_empty() {
        return Err(ctx.err(line, format!("{cf}.when.{var}"), "list at least one state"));
    }
    let states = &network.states[var];
    for s in &accepted {
        if !states.contains(s) {
            return Err(ctx.err(
                line,
                format!("{cf}.when.{var}"),
                format!("`{s}` is not a state of {var}; valid: {}", list(states)),
            ));
        }
    }
    Ok((vi, accepted))
}

/// Every effect combination must reach some case, and every case must be reachable.
fn check_coverage(
    ctx: &Ctx,
    cases: &[EffectCase],
    field: &str,
    rule_line: Option<u64>,
    vocabulary: &RuleVocabulary,
) -> Result<(), TaskError> {
    let mut first_hit = vec![false; cases.len()];
    for t in &vocabulary.all_tuples {
        match cases.iter().position(|c| c.matches(t)) {
            Some(i) => first_hit[i] = true,
            None => {
                let desc: Vec<String> = vocabulary
                    .network
                    .effects
                    .iter()
                    .zip(t)
                    .map(|(e, s)| format!("{e}={s}"))
                    .collect();
                return Err(ctx.err(
                    rule_line,
                    format!("{field}.cases"),
                    format!("no case covers the effects ({}); add a matching case or a final `otherwise`", desc.join(", ")),
                ));
            }
        }
    }
    if let Some(i) = first_hit.iter().position(|h| !h) {
        return Err(ctx.err(
            cases[i].line,
            format!("{field}.cases[{i}]"),
            "this case never applies: earlier cases already cover every effect combination it matches",
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Equalities and quirks (checked against the partly built task).
// ---------------------------------------------------------------------------------------

/// Validates equality declarations against a (partly) built task. `existing` are equalities
/// already declared, whose names the new ones must not repeat.
pub(super) fn equalities(
    ctx: &Ctx,
    task: &Task,
    raw: &[EqualityFile],
    prefix: &str,
    existing: &[Equality],
) -> Result<Vec<Equality>, TaskError> {
    let mut equalities = Vec::new();
    for (i, eq) in raw.iter().enumerate() {
        let field = format!("{prefix}[{i}]");
        check_name_free(ctx, &eq.name, &format!("{field}.name"))?;
        if existing
            .iter()
            .chain(equalities.iter())
            .any(|e: &Equality| e.name == eq.name.value)
        {
            return Err(ctx.at(
                &eq.name,
                format!("{field}.name"),
                format!("equality `{}` is declared twice", eq.name.value),
            ));
        }
        let kind = match (&eq.mirror, &eq.entries) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(ctx.at(&eq.name, &field, "give exactly one of `mirror` (a slot permutation) or `entries` (equal tensor entries)"));
            }
            (Some(m), None) => validate_mirror(ctx, task, m, &eq.name, &field)?,
            (None, Some(entries)) => equal_entries(ctx, task, entries, &eq.name, &field)?,
        };
        equalities.push(Equality {
            name: eq.name.value.clone(),
            note: eq.note.clone(),
            line: line_of(&eq.name.referenced),
            kind,
        });
    }
    Ok(equalities)
}

fn equal_entries(
    ctx: &Ctx,
    task: &Task,
    entries: &[EntryFile],
    name: &Spanned<String>,
    field: &str,
) -> Result<EqualityKind, TaskError> {
    if entries.len() < 2 {
        return Err(ctx.at(
            name,
            format!("{field}.entries"),
            "list at least two entries to be equal",
        ));
    }
    let action_names = task.action_names();
    let mut out = Vec::new();
    for (k, e) in entries.iter().enumerate() {
        let ef = format!("{field}.entries[{k}]");
        let action = ctx.lookup(&action_names, "action", &e.action, format!("{ef}.action"))?;
        let from = entry_state(ctx, task, &e.from, format!("{ef}.from"))?;
        let to = entry_state(ctx, task, &e.to, format!("{ef}.to"))?;
        out.push(TransitionEntry { action, from, to });
    }
    Ok(EqualityKind::Entries(out))
}

fn entry_state(
    ctx: &Ctx,
    task: &Task,
    state: &Spanned<String>,
    field: String,
) -> Result<usize, TaskError> {
    task.parse_state(&state.value).ok_or_else(|| {
        ctx.at(
            state,
            field,
            format!(
                "unknown state `{}`; expected {}",
                state.value,
                task.state_name_hint()
            ),
        )
    })
}

fn validate_mirror(
    ctx: &Ctx,
    task: &Task,
    mirror: &BTreeMap<String, Spanned<String>>,
    name: &Spanned<String>,
    field: &str,
) -> Result<EqualityKind, TaskError> {
    let n = task.slots.len();
    // Slots the mirror does not list map to themselves.
    let mut slot_map: Vec<usize> = (0..n).collect();
    for (from, to) in mirror {
        let mf = format!("{field}.mirror.{from}");
        let f = ctx.lookup_at(&task.slots, "slot", from, to, &mf)?;
        let t = ctx.lookup(&task.slots, "slot", to, &mf)?;
        slot_map[f] = t;
    }
    let mut image = slot_map.clone();
    image.sort();
    if image != (0..n).collect::<Vec<_>>() {
        return Err(ctx.at(
            name,
            format!("{field}.mirror"),
            format!(
                "the mirror must map every slot ({}) to a distinct slot",
                list(&task.slots)
            ),
        ));
    }
    let mut action_map = Vec::new();
    for a in &task.actions {
        let target = task
            .actions
            .iter()
            .position(|b| b.primitive == a.primitive && b.slot == slot_map[a.slot])
            .ok_or_else(|| {
                ctx.at(
                    name,
                    format!("{field}.mirror"),
                    format!(
                        "action `{}` ({} on {}) has no mirror image: no action applies {} on {}",
                        a.name,
                        task.primitives[a.primitive].name,
                        task.slots[a.slot],
                        task.primitives[a.primitive].name,
                        task.slots[slot_map[a.slot]]
                    ),
                )
            })?;
        action_map.push(target);
    }
    Ok(EqualityKind::Mirror {
        slot_map,
        action_map,
    })
}

fn validate_quirk(ctx: &Ctx, task: &Task, i: usize, q: &QuirkFile) -> Result<Quirk, TaskError> {
    let field = format!("quirks[{i}]");
    check_name_free(ctx, &q.name, &format!("{field}.name"))?;
    let action = ctx.lookup(
        &task.action_names(),
        "action",
        &q.action,
        format!("{field}.action"),
    )?;
    let acting_slot = task.actions[action].slot;
    let object_names = names_of(&task.objects, |o| &o.name);
    let mut objects = Vec::new();
    for (k, o) in q.objects.iter().enumerate() {
        let of = format!("{field}.objects[{k}]");
        let idx = ctx.lookup(&object_names, "object", o, &of)?;
        if idx == task.empty_object {
            return Err(ctx.at(
                o,
                of,
                "acting on an empty slot is always a self-loop; quirks apply to objects",
            ));
        }
        objects.push(idx);
    }
    let slot_list = |items: &[Spanned<String>], key: &str| {
        quirk_slots(ctx, task, &format!("{field}.{key}"), items, acting_slot)
    };
    let occupied = slot_list(&q.occupied, "occupied")?;
    let empty = slot_list(&q.empty, "empty")?;
    if let Some(s) = occupied.iter().find(|s| empty.contains(s)) {
        return Err(ctx.at(
            &q.name,
            &field,
            format!(
                "slot `{}` cannot be both occupied and empty",
                task.slots[*s]
            ),
        ));
    }
    check_dist(ctx, &q.outcome, &format!("{field}.outcome"))?;
    Ok(Quirk {
        name: q.name.value.clone(),
        source: q.source.clone(),
        line: line_of(&q.name.referenced),
        action,
        objects,
        occupied,
        empty,
        outcome: q.outcome.value,
    })
}

/// A quirk's `occupied` or `empty` slot list (at field path `list_field`): known slots other
/// than the one the action acts on.
fn quirk_slots(
    ctx: &Ctx,
    task: &Task,
    list_field: &str,
    items: &[Spanned<String>],
    acting_slot: usize,
) -> Result<Vec<usize>, TaskError> {
    let mut out = Vec::new();
    for (k, s) in items.iter().enumerate() {
        let sf = format!("{list_field}[{k}]");
        let idx = ctx.lookup(&task.slots, "slot", s, &sf)?;
        if idx == acting_slot {
            return Err(ctx.at(
                s,
                sf,
                format!(
                    "`{}` is the slot the action acts on; list other slots",
                    s.value
                ),
            ));
        }
        out.push(idx);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use crate::Task;

    /// A rule that lists an object twice is an error naming the rule itself (the check
    /// used to index the lines of the rules read so far and panicked).
    #[test]
    fn rule_listing_an_object_twice_is_an_error() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../datasets/recycling/task.yaml"
        ))
        .unwrap();
        let once = "    objects: [Box]\n";
        assert_eq!(text.matches(once).count(), 1);
        // The rule's line is that of its `primitive:`, the line before `objects:`.
        let line = text[..text.find(once).unwrap()].lines().count();
        let twice = text.replace(once, "    objects: [Box, Box]\n");
        let err = Task::from_yaml(&twice, "t.yaml").unwrap_err().to_string();
        assert!(
            err.starts_with("t.yaml:") && err.contains("`outcomes[0].objects[1]`"),
            "{err}"
        );
        assert!(
            err.ends_with(&format!(
                "Grasp on Box already has a rule (outcomes[0] at line {line})"
            )),
            "{err}"
        );
    }
}
