//! The command line of a `command` stage: split into words like a shell would, without one,
//! and its placeholders (`{inputs.NAME}`, `{outputs.NAME}`, `{params.NAME}`, `{seed}`) filled
//! after splitting, so that a value cannot inject arguments or shell syntax; with
//! `shell: true`, values reach the script as positional parameters (`"$1"`), never as text.

use serde_json::Value;
use std::collections::BTreeMap;

/// Splits a command line into words: whitespace separates, single quotes keep everything,
/// double quotes keep everything but `\"` and `\\`, a backslash outside quotes escapes the
/// next character.
pub fn split_words(line: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    lex(line, |t| match t {
        Lexed::Char(c) => cur.push(c),
        Lexed::End => out.push(std::mem::take(&mut cur)),
    })?;
    if out.is_empty() {
        return Err("`run` is empty".into());
    }
    Ok(out)
}

/// Whether [`split_words`] accepts `line`, without building its words (the plan's check of
/// every instance: the words are built again when the command runs).
pub fn splits(line: &str) -> bool {
    let mut words = 0usize;
    lex(line, |t| words += usize::from(t == Lexed::End)).is_ok() && words > 0
}

/// What [`lex`] reads: a character of the current word, or the end of a word.
#[derive(PartialEq)]
enum Lexed {
    Char(char),
    End,
}

/// The shell-like reading of [`split_words`], one character or word end at a time.
fn lex(line: &str, mut emit: impl FnMut(Lexed)) -> Result<(), String> {
    let mut in_word = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\'' => {
                in_word = true;
                loop {
                    match chars.next() {
                        Some('\'') => break,
                        Some(x) => emit(Lexed::Char(x)),
                        None => return Err(format!("unterminated ' in `{line}`")),
                    }
                }
            }
            '"' => {
                in_word = true;
                loop {
                    match chars.next() {
                        Some('"') => break,
                        Some('\\') => match chars.next() {
                            Some(x @ ('"' | '\\')) => emit(Lexed::Char(x)),
                            Some(x) => {
                                emit(Lexed::Char('\\'));
                                emit(Lexed::Char(x));
                            }
                            None => return Err(format!("unterminated \" in `{line}`")),
                        },
                        Some(x) => emit(Lexed::Char(x)),
                        None => return Err(format!("unterminated \" in `{line}`")),
                    }
                }
            }
            '\\' => {
                in_word = true;
                match chars.next() {
                    Some(x) => emit(Lexed::Char(x)),
                    None => return Err(format!("`{line}` ends with a backslash")),
                }
            }
            c if c.is_whitespace() => {
                if in_word {
                    emit(Lexed::End);
                    in_word = false;
                }
            }
            c => {
                in_word = true;
                emit(Lexed::Char(c));
            }
        }
    }
    if in_word {
        emit(Lexed::End);
    }
    Ok(())
}

/// One piece of a word: text, or a placeholder (`inputs.csv`, `outputs.plot`, `params.x`,
/// `seed`).
#[derive(Debug, Clone, PartialEq)]
enum Piece {
    Text(String),
    Hole(String),
}

fn pieces(word: &str) -> Result<Vec<Piece>, String> {
    let mut out = Vec::new();
    let mut text = String::new();
    let mut chars = word.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '{' if chars.peek() == Some(&'{') => {
                chars.next();
                text.push('{');
            }
            '}' if chars.peek() == Some(&'}') => {
                chars.next();
                text.push('}');
            }
            '{' => {
                let mut name = String::new();
                loop {
                    match chars.next() {
                        Some('}') => break,
                        Some(x) => name.push(x),
                        None => {
                            return Err(format!(
                                "unterminated `{{` in `{word}` (write `{{{{` for a brace)"
                            ));
                        }
                    }
                }
                if !text.is_empty() {
                    out.push(Piece::Text(std::mem::take(&mut text)));
                }
                out.push(Piece::Hole(name.trim().to_string()));
            }
            '}' => {
                return Err(format!(
                    "unmatched `}}` in `{word}` (write `}}}}` for a brace)"
                ));
            }
            c => text.push(c),
        }
    }
    if !text.is_empty() {
        out.push(Piece::Text(text));
    }
    Ok(out)
}

/// What placeholders stand for.
pub struct Bindings {
    /// Input name → paths relative to the scratch directory.
    pub inputs: BTreeMap<String, Vec<String>>,
    /// Output name → path relative to the scratch directory.
    pub outputs: BTreeMap<String, String>,
    pub params: BTreeMap<String, Value>,
    pub seed: u64,
}

impl Bindings {
    fn lookup(&self, hole: &str) -> Result<Vec<String>, String> {
        let scalar = |v: &Value| match v {
            Value::String(s) => Ok(s.clone()),
            Value::Number(_) | Value::Bool(_) => Ok(v.to_string()),
            other => Err(format!(
                "`{{{hole}}}` is {other}: only strings, numbers and booleans can be substituted"
            )),
        };
        if hole == "seed" {
            return Ok(vec![self.seed.to_string()]);
        }
        let (ns, name) = hole.split_once('.').unwrap_or((hole, ""));
        let unknown = |names: Vec<&String>| {
            let valid = if names.is_empty() {
                format!("this stage has no {ns}")
            } else {
                let listed: Vec<String> = names.iter().map(|k| format!("{{{ns}.{k}}}")).collect();
                format!("{ns}: {}", listed.join(", "))
            };
            format!("unknown placeholder `{{{hole}}}` ({valid})")
        };
        match ns {
            "inputs" => self
                .inputs
                .get(name)
                .cloned()
                .ok_or_else(|| unknown(self.inputs.keys().collect())),
            "outputs" => self
                .outputs
                .get(name)
                .map(|p| vec![p.clone()])
                .ok_or_else(|| unknown(self.outputs.keys().collect())),
            "params" => self
                .params
                .get(name)
                .ok_or_else(|| unknown(self.params.keys().collect()))
                .and_then(|v| scalar(v).map(|s| vec![s])),
            _ => Err(format!(
                "unknown placeholder `{{{hole}}}`; this stage's placeholders are {}",
                self.valid_placeholders()
            )),
        }
    }

    /// Every placeholder these bindings fill, for a message.
    fn valid_placeholders(&self) -> String {
        let inputs = self.inputs.keys().map(|k| format!("{{inputs.{k}}}"));
        let outputs = self.outputs.keys().map(|k| format!("{{outputs.{k}}}"));
        let params = self.params.keys().map(|k| format!("{{params.{k}}}"));
        inputs
            .chain(outputs)
            .chain(params)
            .chain(["{seed}".to_string()])
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Checks a command line against these bindings before anything runs: every
    /// placeholder names an input, output or param (a scalar) of the stage, and the line
    /// splits (or, with `shell`, quotes its placeholders) as it will when run. The error
    /// carries the offending placeholder as written inside the braces, when one is at fault.
    pub fn check(&self, template: &str, shell: bool) -> Result<(), (Option<String>, String)> {
        for piece in pieces(template).unwrap_or_default() {
            if let Piece::Hole(h) = piece {
                self.lookup(&h).map_err(|m| (Some(h), m))?;
            }
        }
        let filled = if shell {
            self.shell_script(template).map(drop)
        } else {
            self.argv(template).map(drop)
        };
        filled.map_err(|m| (None, m))
    }

    /// The argument vector of a shell-free command: each word of the template with its
    /// placeholders filled; a word that is exactly one placeholder of several items becomes
    /// several arguments.
    pub fn argv(&self, template: &str) -> Result<Vec<String>, String> {
        let mut out = Vec::new();
        for word in split_words(template)? {
            let ps = pieces(&word)?;
            if let [Piece::Hole(h)] = ps.as_slice() {
                out.extend(self.lookup(h)?);
                continue;
            }
            let mut w = String::new();
            for p in ps {
                match p {
                    Piece::Text(t) => w.push_str(&t),
                    Piece::Hole(h) => w.push_str(&self.lookup(&h)?.join(" ")),
                }
            }
            out.push(w);
        }
        Ok(out)
    }

    /// The script for `sh -c` and its positional parameters: each placeholder becomes a
    /// reference to a parameter (`"${1}"` outside quotes, `${1}` inside `"…"`), so a value
    /// is never read as shell syntax wherever the placeholder sits. A placeholder inside
    /// `'…'` is refused: the shell would not expand it there.
    pub fn shell_script(&self, template: &str) -> Result<(String, Vec<String>), String> {
        let mut script = String::new();
        let mut values: Vec<String> = Vec::new();
        let mut quote = Quote::None;
        for p in pieces(template)? {
            match p {
                Piece::Text(t) => {
                    quote = quote.after(&t);
                    script.push_str(&t);
                }
                Piece::Hole(h) => {
                    if quote == Quote::Single {
                        return Err(format!(
                            "`{{{h}}}` is inside '…' in a `shell: true` command, where the shell would not expand it; write it outside the quotes or inside \"…\""
                        ));
                    }
                    let refs: Vec<String> = self
                        .lookup(&h)?
                        .into_iter()
                        .map(|v| {
                            values.push(v);
                            let n = values.len();
                            if quote == Quote::Double {
                                format!("${{{n}}}")
                            } else {
                                format!("\"${{{n}}}\"")
                            }
                        })
                        .collect();
                    script.push_str(&refs.join(" "));
                }
            }
        }
        Ok((script, values))
    }
}

/// Where a shell script's text stands: outside quotes, inside `'…'` or inside `"…"`.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Quote {
    None,
    Single,
    Double,
}

impl Quote {
    /// The state after reading `text` (backslash escapes outside `'…'` skip a character).
    /// Only which quotes a placeholder sits in depends on this; a misreading (say, quotes
    /// inside `$(…)`) can change word splitting, never make a value run as code.
    fn after(self, text: &str) -> Quote {
        let mut q = self;
        let mut chars = text.chars();
        while let Some(c) = chars.next() {
            q = match (q, c) {
                (Quote::None | Quote::Double, '\\') => {
                    chars.next();
                    q
                }
                (Quote::None, '\'') => Quote::Single,
                (Quote::None, '"') => Quote::Double,
                (Quote::Single, '\'') | (Quote::Double, '"') => Quote::None,
                _ => q,
            };
        }
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// The plan's check without the words says yes exactly when the split succeeds.
    #[test]
    fn splits_agrees_with_split_words() {
        let lines = [
            "",
            "   ",
            "''",
            "\"\"",
            "a",
            " a  b ",
            "echo 'x y' \"z \\\" w\" q\\ r",
            "echo 'open",
            "echo \"open",
            "echo \"open\\",
            "echo \\",
            "a\tb\nc",
            "echo {outputs.o} > {outputs.o}",
        ];
        let mut ok = 0;
        for l in lines {
            assert_eq!(splits(l), split_words(l).is_ok(), "{l:?}");
            ok += usize::from(splits(l));
        }
        assert_eq!(ok, 7);
    }

    #[test]
    fn words_split_like_a_shell_without_one() {
        assert_eq!(
            split_words(r#"python3 'a b' "c \"d\"" e\ f  {inputs.x}"#).unwrap(),
            ["python3", "a b", "c \"d\"", "e f", "{inputs.x}"]
        );
        assert!(split_words("a 'b").is_err());
        assert!(split_words("   ").is_err());
    }

    #[test]
    fn placeholders_fill_words_without_injection() {
        let b = Bindings {
            inputs: [(
                "csv".to_string(),
                vec!["inputs/csv/a.csv".into(), "inputs/csv/b.csv".into()],
            )]
            .into(),
            outputs: [("plot".to_string(), "outputs/p.png".to_string())].into(),
            params: [
                ("title".to_string(), json!("x; rm -rf /")),
                ("n".to_string(), json!(3)),
            ]
            .into(),
            seed: 7,
        };
        assert_eq!(
            b.argv("plot {inputs.csv} --out={outputs.plot} -t {params.title} -n {params.n} -s {seed} {{lit}}").unwrap(),
            [
                "plot", "inputs/csv/a.csv", "inputs/csv/b.csv", "--out=outputs/p.png", "-t", "x; rm -rf /", "-n", "3", "-s", "7", "{lit}"
            ]
        );
        assert_eq!(
            b.shell_script("echo {params.title} > {outputs.plot}")
                .unwrap(),
            (
                r#"echo "${1}" > "${2}""#.to_string(),
                vec!["x; rm -rf /".to_string(), "outputs/p.png".to_string()]
            )
        );
        // Inside "…" the reference needs no quotes of its own; several items, several refs.
        assert_eq!(
            b.shell_script(r#"echo "n={params.n} {inputs.csv}" \' {seed}"#)
                .unwrap()
                .0,
            r#"echo "n=${1} ${2} ${3}" \' "${4}""#
        );
        let e = b.shell_script("echo 'x {params.n}'").unwrap_err();
        assert!(e.contains("inside '…'"), "{e}");
        let e = b.argv("x {inputs.nope}").unwrap_err();
        assert!(e.contains("inputs: {inputs.csv}"), "{e}");
        assert!(b.argv("x {other}").is_err());
    }
}
