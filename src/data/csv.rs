//! CSV with a header of named columns.
//!
//! Roles are given by [`CsvColumns`](super::CsvColumns): an optional episode-id column
//! (default `episode` if present; otherwise the rows are cut into episodes of the fixed length),
//! an optional time-step column (default `t` if present, strictly increasing within an episode),
//! and the state, action and feature columns (explicit names or a name prefix). Other columns are
//! ignored. Errors name the **line of the file, 1-based, the header being line 1**, and the
//! column.
//!
//! The file is read into memory once and parsed record by record into one reused buffer; values
//! go straight into the flat row-major arrays.

use std::collections::HashMap;
use std::fs;
use std::path::Path;

use super::assemble::{self, Flat, FlatActions, Run};
use super::npy::float_index;
use super::{ActionKind, Columns, Dataset, LoadOptions};
use crate::error::{Error, Result};

/// Loads a dataset from a CSV file. Options out of range ([`LoadOptions::validate`]) are an
/// [`crate::Error::Setting`], found before the file is read.
pub fn load_csv(path: &Path, opts: &LoadOptions) -> Result<Dataset> {
    opts.validate()?;
    let bytes = fs::read(path).map_err(|e| Error::io(format!("reading {}", path.display()), e))?;
    let mut rdr = ::csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(::csv::Trim::All)
        .from_reader(&bytes[..]);
    let mut lines_at = LineCounter::default();
    let mut rec = ::csv::StringRecord::new();
    if !read(path, &mut rdr, &mut rec)? {
        return Err(Error::input(
            path,
            "",
            "empty file (expected a header line of column names)",
        ));
    }
    let names: Vec<String> = rec.iter().map(str::to_string).collect();
    let roles = Roles::resolve(path, &names, opts)?;
    let width = names.len();
    let single_action = roles.actions.len() == 1;
    if opts.actions == ActionKind::Discrete && !single_action {
        return Err(Error::input(
            path,
            "line 1",
            format!(
                "discrete actions need exactly one action column, found {} ({})",
                roles.actions.len(),
                roles.list(&names, &roles.actions)
            ),
        ));
    }
    if roles.episode.is_none() && opts.episode_len.is_none() {
        return Err(Error::input(
            path,
            "line 1",
            format!(
                "no episode column and no fixed episode length (expected a column `{}` or an episode length; columns: {})",
                opts.csv.episode.as_deref().unwrap_or("episode"),
                names.join(", ")
            ),
        ));
    }
    if roles.episode.is_some() && opts.truncate {
        return Err(Error::Invalid(
            "truncate applies to fixed-length episodes only, but the CSV has an episode column"
                .to_string(),
        ));
    }

    let (ds, da, q) = (
        roles.states.len(),
        roles.actions.len(),
        roles.features.len(),
    );
    let mut states = Vec::new();
    let mut actions = Vec::new();
    let mut features = Vec::new();
    let mut lines: Vec<u64> = Vec::new();
    let mut runs: Vec<Run> = Vec::new();
    let mut ended: HashMap<String, (u64, u64)> = HashMap::new();
    let mut current = String::new();
    let mut prev_t: Option<(f64, u64)> = None;
    let mut integer_text = single_action;
    let mut not_index: Option<(u64, String)> = None;
    let mut too_big: Option<(u64, usize)> = None;
    let mut max_index: Option<usize> = None;

    let mut row = 0usize;
    while read(path, &mut rdr, &mut rec)? {
        let line = lines_at.line(&bytes, rec.position().map_or(0, |p| p.byte()));
        if rec.len() != width {
            return Err(Error::input(
                path,
                format!("line {line}"),
                format!("{} fields (expected {width}, as in the header)", rec.len()),
            ));
        }
        let mut new_episode = row == 0;
        if let Some(c) = roles.episode {
            let id = &rec[c];
            if id.is_empty() {
                return Err(Error::input(
                    path,
                    format!("line {line}, column `{}`", names[c]),
                    "empty episode id (expected an id on every row)",
                ));
            }
            if row == 0 || id != current {
                if row > 0 {
                    let first = lines[runs_start(&runs)];
                    close_run(&mut runs, &mut ended, &current, row, first, lines[row - 1]);
                }
                if let Some(&(a, b)) = ended.get(id) {
                    return Err(Error::input(
                        path,
                        format!("line {line}, column `{}`", names[c]),
                        format!(
                            "episode `{id}` reappears after its run ended (lines {a}–{b}); expected each episode's rows to be contiguous"
                        ),
                    ));
                }
                current.clear();
                current.push_str(id);
                runs.push(Run {
                    start: row,
                    end: row,
                    label: Some(current.clone()),
                });
                new_episode = true;
            }
        } else if let Some(len) = opts.episode_len {
            new_episode = row.is_multiple_of(len.max(1));
        }
        if let Some(c) = roles.time {
            let t = number(path, line, &names[c], &rec[c])?;
            if let (false, Some((pt, pl))) = (new_episode, prev_t) {
                if t <= pt {
                    return Err(Error::input(
                        path,
                        format!("line {line}, column `{}`", names[c]),
                        format!("time step {t} does not increase within the episode (previous step {pt} on line {pl})"),
                    ));
                }
            }
            prev_t = Some((t, line));
        }
        for &c in &roles.states {
            states.push(number(path, line, &names[c], &rec[c])?);
        }
        for &c in &roles.features {
            features.push(number(path, line, &names[c], &rec[c])?);
        }
        for &c in &roles.actions {
            let text = &rec[c];
            let x = number(path, line, &names[c], text)?;
            actions.push(x);
            if single_action {
                integer_text &= is_integer_literal(text);
                match float_index(x) {
                    None => {
                        if opts.actions == ActionKind::Discrete {
                            return Err(not_an_index(path, line, &names[c], text));
                        }
                        if not_index.is_none() {
                            not_index = Some((line, text.to_string()));
                        }
                    }
                    Some(a) => {
                        max_index = max_index.max(Some(a));
                        if too_big.is_none() && opts.n_actions.is_some_and(|n| a >= n) {
                            too_big = Some((line, a));
                        }
                    }
                }
            }
        }
        lines.push(line);
        row += 1;
    }
    if row == 0 {
        return Err(Error::input(
            path,
            "",
            "no data rows after the header (expected at least one step)",
        ));
    }
    let describe = |a: usize, b: usize| format!("lines {}–{}", lines[a], lines[b]);
    let runs = if roles.episode.is_some() {
        let start = runs_start(&runs);
        close_run(
            &mut runs,
            &mut ended,
            &current,
            row,
            lines[start],
            lines[row - 1],
        );
        if let Some(len) = opts.episode_len {
            assemble::check_run_lengths(path, &runs, len, &describe)?;
        }
        runs
    } else {
        let len = opts.episode_len.expect("checked above");
        assemble::fixed_runs(path, row, len, opts.truncate, &describe)?
    };

    let discrete = match opts.actions {
        ActionKind::Discrete => true,
        ActionKind::Continuous => false,
        ActionKind::Auto => integer_text,
    };
    let actions = if discrete {
        let c = roles.actions[0];
        if let Some((line, text)) = not_index {
            return Err(not_an_index(path, line, &names[c], &text));
        }
        let n_actions = assemble::n_actions(opts.n_actions, max_index);
        if let Some((line, a)) = too_big {
            return Err(Error::input(
                path,
                format!("line {line}, column `{}`", names[c]),
                format!(
                    "action {a} is outside 0..{n_actions} (expected {n_actions} discrete actions)"
                ),
            ));
        }
        FlatActions::Discrete {
            n_actions,
            values: actions.iter().map(|&x| x as usize).collect(),
        }
    } else {
        FlatActions::Continuous {
            dim: da,
            values: actions,
        }
    };
    let flat = Flat {
        state_dim: ds,
        states,
        actions,
        n_features: q,
        features,
    };
    let state_names = roles.states.iter().map(|&c| names[c].clone()).collect();
    let feature_names = roles.features.iter().map(|&c| names[c].clone()).collect();
    assemble::dataset(path, flat, runs, opts, state_names, feature_names)
}

/// The 1-based line on which a record starts. The csv crate reports a record's position where
/// the previous record's terminator began (before a CRLF's `\n` and before skipped blank lines),
/// so the line is counted here: skip line breaks from that byte, count `\n` up to the first byte
/// of the record, incrementally (one pass over the file in total).
#[derive(Default)]
struct LineCounter {
    offset: usize,
    newlines: u64,
}

impl LineCounter {
    fn line(&mut self, bytes: &[u8], position: u64) -> u64 {
        let mut start = (position as usize).clamp(self.offset, bytes.len());
        while start < bytes.len() && matches!(bytes[start], b'\r' | b'\n') {
            start += 1;
        }
        self.newlines += bytes[self.offset..start]
            .iter()
            .filter(|&&b| b == b'\n')
            .count() as u64;
        self.offset = start;
        self.newlines + 1
    }
}

fn runs_start(runs: &[Run]) -> usize {
    runs.last().map_or(0, |r| r.start)
}

/// Ends the open run at row `end` and remembers the lines it covered.
fn close_run(
    runs: &mut [Run],
    ended: &mut HashMap<String, (u64, u64)>,
    id: &str,
    end: usize,
    first_line: u64,
    last_line: u64,
) {
    if let Some(r) = runs.last_mut() {
        r.end = end;
    }
    ended.insert(id.to_string(), (first_line, last_line));
}

/// Reads the next record; `false` at the end. Parse errors (e.g. invalid UTF-8) name the line.
fn read(
    path: &Path,
    rdr: &mut ::csv::Reader<&[u8]>,
    rec: &mut ::csv::StringRecord,
) -> Result<bool> {
    rdr.read_record(rec).map_err(|e| {
        let at = e
            .position()
            .map_or(String::new(), |p| format!("line {}", p.line()));
        match e.into_kind() {
            ::csv::ErrorKind::Io(io) => Error::io(format!("reading {}", path.display()), io),
            ::csv::ErrorKind::Utf8 { err, .. } => Error::input(
                path,
                at,
                format!("invalid UTF-8 ({err}); expected a UTF-8 text file"),
            ),
            other => Error::input(path, at, format!("malformed CSV: {other:?}")),
        }
    })
}

/// A finite number from a field.
fn number(path: &Path, line: u64, column: &str, text: &str) -> Result<f64> {
    let at = || format!("line {line}, column `{column}`");
    if text.is_empty() {
        return Err(Error::input(path, at(), "empty field (expected a number)"));
    }
    let x: f64 = text
        .parse()
        .map_err(|_| Error::input(path, at(), format!("`{text}` is not a number")))?;
    if !x.is_finite() {
        return Err(Error::input(
            path,
            at(),
            format!("value `{text}` is not finite (expected a finite number)"),
        ));
    }
    Ok(x)
}

fn not_an_index(path: &Path, line: u64, column: &str, text: &str) -> Error {
    Error::input(
        path,
        format!("line {line}, column `{column}`"),
        format!("`{text}` is not an integer ≥ 0 (expected a discrete action index)"),
    )
}

/// `0`, `12`, `-3`, `+4`: an optional sign and at least one digit, nothing else.
fn is_integer_literal(text: &str) -> bool {
    let digits = text.strip_prefix(['-', '+']).unwrap_or(text);
    !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())
}

/// Which column index plays which role.
struct Roles {
    episode: Option<usize>,
    time: Option<usize>,
    states: Vec<usize>,
    actions: Vec<usize>,
    features: Vec<usize>,
}

impl Roles {
    fn resolve(path: &Path, names: &[String], opts: &LoadOptions) -> Result<Roles> {
        let header = "line 1";
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() {
                return Err(Error::input(
                    path,
                    header,
                    format!(
                        "column {} has an empty name (expected a named column)",
                        i + 1
                    ),
                ));
            }
            if names[..i].contains(n) {
                return Err(Error::input(
                    path,
                    header,
                    format!("column `{n}` appears twice (expected unique column names)"),
                ));
            }
        }
        let available = || names.join(", ");
        let find = |name: &str, role: &str| {
            names.iter().position(|n| n == name).ok_or_else(|| {
                Error::input(
                    path,
                    header,
                    format!(
                        "no {role} column `{name}` (available columns: {})",
                        available()
                    ),
                )
            })
        };
        let optional = |given: &Option<String>, default: &str, role: &str| match given {
            Some(name) => find(name, role).map(Some),
            None => Ok(names.iter().position(|n| n == default)),
        };
        let pick = |cols: &Columns, role: &str| -> Result<Vec<usize>> {
            match cols {
                Columns::Names(list) => {
                    if list.is_empty() {
                        return Err(Error::setting(
                            format!("csv.{role}s"),
                            "[]",
                            format!("at least one {role} column"),
                        ));
                    }
                    list.iter().map(|n| find(n, role)).collect()
                }
                Columns::Prefix(p) => {
                    let found: Vec<usize> = (0..names.len())
                        .filter(|&i| names[i].starts_with(p.as_str()))
                        .collect();
                    if found.is_empty() {
                        Err(Error::input(
                            path,
                            header,
                            format!(
                                "no {role} column starts with `{p}` (available columns: {})",
                                available()
                            ),
                        ))
                    } else {
                        Ok(found)
                    }
                }
            }
        };
        let roles = Roles {
            episode: optional(&opts.csv.episode, "episode", "episode")?,
            time: optional(&opts.csv.time, "t", "time-step")?,
            states: pick(&opts.csv.states, "state")?,
            actions: pick(&opts.csv.actions, "action")?,
            features: pick(&opts.csv.features, "feature")?,
        };
        let mut role_of: Vec<Option<&str>> = vec![None; names.len()];
        let all = [
            ("episode", roles.episode.as_slice()),
            ("time-step", roles.time.as_slice()),
            ("state", &roles.states[..]),
            ("action", &roles.actions[..]),
            ("feature", &roles.features[..]),
        ];
        for (role, cols) in all {
            for &c in cols {
                if let Some(other) = role_of[c] {
                    return Err(Error::input(
                        path,
                        header,
                        format!("column `{}` is chosen both as {other} and as {role} column (expected one role per column)", names[c]),
                    ));
                }
                role_of[c] = Some(role);
            }
        }
        Ok(roles)
    }

    fn list(&self, names: &[String], cols: &[usize]) -> String {
        cols.iter()
            .map(|&c| format!("`{}`", names[c]))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_literals_are_sign_and_digits_only() {
        for t in ["0", "12", "-3", "+4"] {
            assert!(is_integer_literal(t), "{t}");
        }
        for t in ["", "-", "1.0", "1e3", "0x1", " 1"] {
            assert!(!is_integer_literal(t), "{t}");
        }
    }
}
