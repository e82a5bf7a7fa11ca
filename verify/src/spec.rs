//! Parsing and validation of a task's symmetry spec (`tasks/*.toml`, see `docs/spec.md`).
//!
//! serde (through the `toml` crate) parses the file into a table; the rows are then read field by
//! field so that every problem is reported as one line naming the file, the field path
//! (`task.mode`, `joints[3].to`, `obs[2].flip`, `known_inconsistencies[0]`, 0-based) and what is
//! wrong. `[train]`, `[env]` and any other top-level table are ignored; unknown fields inside
//! `[task]`, a `[[joints]]` row, an `[[obs]]` row or a `[[known_inconsistencies]]` row are errors.
//!
//! Sizes are bounded before anything is allocated from them: a file of at most [`MAX_FILE_BYTES`],
//! UTF-8, at most [`MAX_JOINTS`] joints and an observation of at most [`MAX_OBS_DIM`] entries (the
//! checks build dense `obs_dim × obs_dim` matrices), counted with the printed dims and again with
//! the dims used (`known_inconsistencies`). The Python reader bounds the printed dims the same way.
//!
//! A spec may name its robot (`task.robot`): the joint table and the blocks several tasks share
//! are then read from `robots/<robot>.toml` in the spec's folder (see [`robot_file`]), checked on
//! their own (a problem there names the robot file), and an `[[obs]]` row `use = "<block>"` takes
//! the robot's block of that name at its place in the spec's observation order. The parsed spec is
//! the one the same spec with the robot's rows written in gives.
//!
//! A spec may declare further generators (`[[generators]]`, docs/spec.md "Several generators"):
//! each lists every joint once (its side, flip and partner under that generator) and every block
//! that is not joint-indexed once (the entries it flips, its partner block), checked as the joint
//! table and the blocks are; [`Spec::generators`] holds them in joint-table and block order.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use toml::{Table, Value};

use crate::error::{one_line, VerifyError};

type Result<T> = std::result::Result<T, VerifyError>;

/// The largest spec file read (bytes); the shipped ones are under 20 KiB.
pub const MAX_FILE_BYTES: u64 = 4 << 20;
/// The most joints (action entries) a spec may list; the shipped ones have at most 52.
pub const MAX_JOINTS: usize = 1024;
/// The largest observation (the blocks' dims plus the one-hot); the shipped ones have at most 462.
pub const MAX_OBS_DIM: usize = 4096;
/// The most generators a spec may have, its joint table's own included (|G| at most 2⁴ = 16: the
/// checks and `dense_operators` build every element's dense matrices).
pub const MAX_GENERATORS: usize = 4;

/// `task.mode`: whether extrinsic blocks are permuted (eq. 8) or only flipped (eq. 9).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// eq. 8: extrinsic blocks permute (`to`) and flip.
    Symmetric,
    /// eq. 9: extrinsic blocks only flip; their `to` is ignored.
    Asymmetric,
}

/// `joints[i].side`: which half of the body a joint belongs to (§2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    L,
    R,
    /// On the symmetry plane: the joint appears in both halves as two virtual copies.
    LR,
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Side::L => "L",
            Side::R => "R",
            Side::LR => "L+R",
        })
    }
}

/// `obs[i].kind` (§2.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Intrinsic,
    Extrinsic,
}

/// The `[task]` table.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    pub name: String,
    pub description: Option<String>,
    pub platform: Option<String>,
    pub source: Option<String>,
    pub mode: Mode,
    /// Append the §2.5 one-hot `(1, 0)` after the last block (default `true`).
    pub side_onehot: bool,
    /// The printed observation total (without the one-hot), if given.
    pub total_obs: Option<usize>,
    /// The printed number of joints, if given.
    pub total_act: Option<usize>,
    /// The robot whose joint table (and shared blocks) the spec takes, if it names one.
    pub robot: Option<String>,
    /// The name of the mirror the joint table and the blocks' `flip`/`to` describe (default
    /// `"mirror"`).
    pub generator: String,
    /// The declared order of the group the generators make, if given (checked by the static audit).
    pub group_order: Option<usize>,
}

/// One `[[joints]]` row (one action entry).
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub side: Side,
    /// F_joint, `1` or `-1`.
    pub flip: i8,
    /// P_joint: index (into the joint list) of the joint this row maps to.
    pub to: usize,
}

/// One `[[obs]]` row.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsBlock {
    pub name: String,
    /// The dimension the operators use (`printed_dim` unless overridden in
    /// `known_inconsistencies`).
    pub dim: usize,
    /// The dimension as written in the spec.
    pub printed_dim: usize,
    pub kind: Kind,
    /// Joint-indexed: entry i follows joints[i] (F_joint, P_joint).
    pub joints: bool,
    /// 0-based indices inside the block (or inside one period) that change sign.
    pub flip: Vec<usize>,
    pub flip_period: Option<usize>,
    /// Index (into the block list) of the block this one maps to; `None` = itself.
    pub to: Option<usize>,
}

impl ObsBlock {
    /// The sign of entry `i` of this block: `-1` if `i` (modulo `flip_period`) is in `flip`.
    pub fn sign(&self, i: usize) -> f64 {
        self.sign_with(&self.flip, i)
    }

    /// The sign of entry `i` under another generator's `flip` list (the block's `flip_period`
    /// holds for every generator).
    pub fn sign_with(&self, flip: &[usize], i: usize) -> f64 {
        let j = match self.flip_period {
            Some(p) => i % p,
            None => i,
        };
        if flip.contains(&j) {
            -1.0
        } else {
            1.0
        }
    }
}

/// What a further generator does to one block that is not joint-indexed (a `generators[g].obs`
/// row).
#[derive(Debug, Clone, PartialEq)]
pub struct GeneratorBlock {
    /// 0-based indices inside the block (or inside one period) that change sign.
    pub flip: Vec<usize>,
    /// Index (into the block list) of the block this one maps to; `None` = itself.
    pub to: Option<usize>,
}

/// One `[[generators]]` row: a further mirror, with its own joint rows and block rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Generator {
    pub name: String,
    /// Per joint, in joint-table order (`joints[j]` is about joint `j`, whatever the row order of
    /// the file): its side, flip and partner (an index into the joint list) under this generator.
    pub joints: Vec<Joint>,
    /// Per block, in block order: `None` for a joint-indexed block (it follows `joints`).
    pub obs: Vec<Option<GeneratorBlock>>,
}

/// Which printed number a `[[known_inconsistencies]]` row is about.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KnownField {
    TotalObs,
    TotalAct,
    /// `obs.<name>.dim`, by block index.
    ObsDim(usize),
}

/// One `[[known_inconsistencies]]` row.
#[derive(Debug, Clone, PartialEq)]
pub struct KnownInconsistency {
    /// As written, e.g. `obs.q.dim`.
    pub field: String,
    pub target: KnownField,
    pub printed: i64,
    pub used: i64,
    pub note: String,
}

/// A validated spec.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// The file name used in messages.
    pub file: String,
    pub task: Task,
    pub joints: Vec<Joint>,
    pub obs: Vec<ObsBlock>,
    pub known_inconsistencies: Vec<KnownInconsistency>,
    /// One line per listed inconsistency: it is accepted, but reported.
    pub warnings: Vec<String>,
    /// The robot file the joints and the `use` blocks come from (`task.robot`), as messages name it.
    pub robot_file: Option<String>,
    /// The further generators (`[[generators]]`), in file order; empty for a spec of one mirror.
    pub generators: Vec<Generator>,
}

/// Reads and validates the spec at `path`; messages name the file as `path` is written.
/// Only a regular file of at most [`MAX_FILE_BYTES`] is read (a FIFO or a device would block, a
/// directory has no text).
pub fn load(path: impl AsRef<Path>) -> Result<Spec> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let meta = std::fs::metadata(path).map_err(|e| io_error(&file, format!("cannot read: {e}")))?;
    let bytes = read_bounded(path, &file, &meta)?;
    parse_bytes(&bytes, &file)
}

fn io_error(file: &str, msg: String) -> VerifyError {
    VerifyError::Io {
        file: file.to_owned(),
        msg: one_line(&msg),
    }
}

/// The bytes of the regular file at `path` (`meta` its metadata), at most [`MAX_FILE_BYTES`].
fn read_bounded(path: &Path, file: &str, meta: &std::fs::Metadata) -> Result<Vec<u8>> {
    use std::io::Read;

    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a directory"
        } else {
            "not a regular file"
        };
        return Err(io_error(file, format!("cannot read: {what}")));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(io_error(
            file,
            format!(
                "cannot read: {} bytes, more than the {MAX_FILE_BYTES} a spec may have",
                meta.len()
            ),
        ));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(|e| io_error(file, format!("cannot read: {e}")))?;
    Ok(bytes)
}

/// Parses and validates a spec file's bytes: UTF-8 text of at most [`MAX_FILE_BYTES`].
pub fn parse_bytes(bytes: &[u8], file: &str) -> Result<Spec> {
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(VerifyError::spec(
            file,
            "file",
            format!("more than the {MAX_FILE_BYTES} bytes a spec may have"),
        ));
    }
    match std::str::from_utf8(bytes) {
        Ok(text) => parse(text, file),
        Err(e) => Err(VerifyError::spec(
            file,
            "file",
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.valid_up_to()
            ),
        )),
    }
}

/// Parses and validates spec text; `file` names the spec in messages and, for a spec that names a
/// robot, locates its robot file ([`robot_file`]).
pub fn parse(text: &str, file: &str) -> Result<Spec> {
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(VerifyError::spec(
            file,
            "file",
            format!("more than the {MAX_FILE_BYTES} bytes a spec may have"),
        ));
    }
    let root: Table = toml::from_str(text).map_err(|e| toml_error(text, file, &e))?;

    let task_t = match root.get("task") {
        None if root.contains_key("robot") => {
            return Err(VerifyError::spec(
                file,
                "task",
                "missing: this is a robot file ([robot]), which a spec names in task.robot",
            ))
        }
        None => return Err(VerifyError::spec(file, "task", "missing table [task]")),
        Some(Value::Table(t)) => t,
        Some(v) => {
            return Err(VerifyError::spec(
                file,
                "task",
                format!("expected a table, got {}", describe(v)),
            ))
        }
    };
    let task = parse_task(&Row::new(file, "task".into(), task_t))?;

    let generator_rows = rows(file, &root, "generators", false)?;
    if !generator_rows.is_empty() {
        if let Some(robot) = &task.robot {
            return Err(VerifyError::spec(
                file,
                "generators",
                format!(
                    "a spec with generators lists its own joint table; this one names robot \
                     '{robot}' (task.robot)"
                ),
            ));
        }
        if task.mode == Mode::Asymmetric {
            return Err(VerifyError::spec(
                file,
                "generators",
                "mode = \"asymmetric\" (eq. 9) allows one generator only, and the spec declares \
                 [[generators]]",
            ));
        }
        if generator_rows.len() > MAX_GENERATORS - 1 {
            return Err(VerifyError::spec(
                file,
                "generators",
                format!(
                    "{} rows, more than the {} a spec may list (|G| at most {})",
                    generator_rows.len(),
                    MAX_GENERATORS - 1,
                    1usize << MAX_GENERATORS
                ),
            ));
        }
    }

    let robot = match &task.robot {
        Some(name) => Some(load_robot(file, name)?),
        None => None,
    };
    let joints = match &robot {
        Some(r) if root.contains_key("joints") => {
            return Err(VerifyError::spec(
                file,
                "joints",
                format!(
                    "the joint table is the robot's, in {}: a spec that names a robot \
                     (task.robot) lists no [[joints]]",
                    r.file
                ),
            ))
        }
        Some(r) => r.joints.clone(),
        None => parse_joint_rows(file, &root)?,
    };

    let obs_rows = rows(file, &root, "obs", true)?;
    let obs_rows = take_robot_blocks(file, &obs_rows, robot.as_ref())?;
    let (mut obs, obs_to_names, block_index) = parse_obs(file, &obs_rows)?;

    let known_rows = rows(file, &root, "known_inconsistencies", false)?;
    let known = parse_known(file, &known_rows, &block_index)?;

    let mut spec = Spec {
        file: file.to_owned(),
        task,
        joints,
        obs: Vec::new(),
        known_inconsistencies: known,
        warnings: Vec::new(),
        robot_file: robot.map(|r| r.file),
        generators: Vec::new(),
    };
    resolve_dims(&mut spec, &mut obs, "not listed in known_inconsistencies")?;
    resolve_obs_to(file, &mut obs, &obs_to_names, &block_index)?;
    spec.obs = obs;
    check_totals(&spec)?;
    spec.generators = parse_generators(&spec, &generator_rows, &block_index)?;
    check_onehot_size(&spec)?;
    // One warning per listed inconsistency: total_act, the blocks in order, then total_obs.
    let mut known: Vec<&KnownInconsistency> = spec.known_inconsistencies.iter().collect();
    known.sort_by_key(|k| match k.target {
        KnownField::TotalAct => 0,
        KnownField::ObsDim(b) => 1 + b,
        KnownField::TotalObs => usize::MAX,
    });
    spec.warnings = known.iter().map(|k| known_warning(file, k)).collect();
    Ok(spec)
}

/// Malformed TOML: `toml: line L, column C: <parser message>`.
fn toml_error(text: &str, file: &str, e: &toml::de::Error) -> VerifyError {
    let msg = one_line(e.message());
    let problem = match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!("line {line}, column {col}: {msg}")
        }
        None => msg,
    };
    VerifyError::spec(file, "toml", problem)
}

fn describe(v: &Value) -> String {
    match v {
        Value::String(s) => format!("string {s:?}"),
        Value::Integer(i) => format!("integer {i}"),
        Value::Float(x) => format!("float {x}"),
        Value::Boolean(b) => format!("boolean {b}"),
        Value::Datetime(d) => format!("datetime {d}"),
        Value::Array(_) => "an array".into(),
        Value::Table(_) => "a table".into(),
    }
}

/// The rows of an array of tables (`[[joints]]`).
fn rows<'a>(file: &str, root: &'a Table, key: &str, required: bool) -> Result<Vec<&'a Table>> {
    match root.get(key) {
        None if required => Err(VerifyError::spec(
            file,
            key,
            format!("missing: the spec lists no [[{key}]] rows"),
        )),
        None => Ok(Vec::new()),
        Some(Value::Array(items)) => {
            if items.is_empty() && required {
                return Err(VerifyError::spec(
                    file,
                    key,
                    format!("empty: the spec lists no [[{key}]] rows"),
                ));
            }
            items
                .iter()
                .enumerate()
                .map(|(i, v)| match v {
                    Value::Table(t) => Ok(t),
                    other => Err(VerifyError::spec(
                        file,
                        format!("{key}[{i}]"),
                        format!("expected a table ([[{key}]] row), got {}", describe(other)),
                    )),
                })
                .collect()
        }
        Some(v) => Err(VerifyError::spec(
            file,
            key,
            format!(
                "expected an array of tables ([[{key}]]), got {}",
                describe(v)
            ),
        )),
    }
}

/// Typed access to one table with field paths in its errors.
struct Row<'a> {
    file: &'a str,
    path: String,
    t: &'a Table,
}

impl<'a> Row<'a> {
    fn new(file: &'a str, path: String, t: &'a Table) -> Self {
        Row { file, path, t }
    }

    fn field(&self, key: &str) -> String {
        format!("{}.{key}", self.path)
    }

    fn err(&self, key: &str, problem: impl Into<String>) -> VerifyError {
        VerifyError::spec(self.file, self.field(key), problem)
    }

    /// Marks `slot` (which row lists, or maps to, one joint or block) as taken by this row, `k` of
    /// its list; where row `prev` took it first, the error `taken(prev)` on `key`.
    fn claim(
        &self,
        key: &str,
        slot: &mut Option<usize>,
        k: usize,
        taken: impl FnOnce(usize) -> String,
    ) -> Result<()> {
        if let Some(prev) = *slot {
            return Err(self.err(key, taken(prev)));
        }
        *slot = Some(k);
        Ok(())
    }

    fn deny_unknown(&self, allowed: &[&str]) -> Result<()> {
        for key in self.t.keys() {
            if !allowed.contains(&key.as_str()) {
                return Err(self.err(
                    key,
                    format!("unknown field (expected one of: {})", allowed.join(", ")),
                ));
            }
        }
        Ok(())
    }

    fn required<T>(&self, key: &str, v: Option<T>) -> Result<T> {
        v.ok_or_else(|| self.err(key, "missing field"))
    }

    fn string(&self, key: &str) -> Result<Option<String>> {
        match self.t.get(key) {
            None => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(v) => Err(self.err(key, format!("expected a string, got {}", describe(v)))),
        }
    }

    /// The required string `key` read as the value of the one of `choices` (text, value) it is.
    fn choice<T: Copy>(&self, key: &str, choices: &[(&str, T)]) -> Result<T> {
        let s = self.required(key, self.string(key)?)?;
        if let Some(&(_, v)) = choices.iter().find(|(text, _)| *text == s) {
            return Ok(v);
        }
        let quoted: Vec<String> = choices
            .iter()
            .map(|(text, _)| format!("\"{text}\""))
            .collect();
        let (last, rest) = quoted.split_last().expect("at least one choice");
        Err(self.err(
            key,
            format!(
                "unknown {key} '{s}' (expected {} or {last})",
                rest.join(", ")
            ),
        ))
    }

    fn int(&self, key: &str) -> Result<Option<i64>> {
        match self.t.get(key) {
            None => Ok(None),
            Some(Value::Integer(i)) => Ok(Some(*i)),
            Some(v) => Err(self.err(key, format!("expected an integer, got {}", describe(v)))),
        }
    }

    /// A non-negative integer (`min` or more).
    fn count(&self, key: &str, min: i64) -> Result<Option<usize>> {
        match self.int(key)? {
            None => Ok(None),
            Some(i) if i < min => Err(self.err(key, format!("must be at least {min}, got {i}"))),
            Some(i) => Ok(Some(i as usize)),
        }
    }

    fn bool(&self, key: &str) -> Result<Option<bool>> {
        match self.t.get(key) {
            None => Ok(None),
            Some(Value::Boolean(b)) => Ok(Some(*b)),
            Some(v) => Err(self.err(key, format!("expected a boolean, got {}", describe(v)))),
        }
    }

    fn index_list(&self, key: &str) -> Result<Option<Vec<usize>>> {
        match self.t.get(key) {
            None => Ok(None),
            Some(Value::Array(items)) => items
                .iter()
                .enumerate()
                .map(|(k, v)| match v {
                    Value::Integer(i) if *i >= 0 => Ok(*i as usize),
                    Value::Integer(i) => {
                        Err(self.err(key, format!("index {i} (entry {k}) is negative")))
                    }
                    other => Err(self.err(
                        key,
                        format!(
                            "entry {k}: expected a non-negative integer, got {}",
                            describe(other)
                        ),
                    )),
                })
                .collect::<Result<Vec<_>>>()
                .map(Some),
            Some(v) => Err(self.err(
                key,
                format!("expected a list of integers, got {}", describe(v)),
            )),
        }
    }
}

fn parse_task(row: &Row) -> Result<Task> {
    row.deny_unknown(&[
        "name",
        "description",
        "platform",
        "source",
        "mode",
        "side_onehot",
        "total_obs",
        "total_act",
        "robot",
        "generator",
        "group_order",
    ])?;
    let name = row.required("name", row.string("name")?)?;
    if name.is_empty() {
        return Err(row.err("name", "must not be empty"));
    }
    let mode = row.choice(
        "mode",
        &[
            ("symmetric", Mode::Symmetric),
            ("asymmetric", Mode::Asymmetric),
        ],
    )?;
    Ok(Task {
        name,
        description: row.string("description")?,
        platform: row.string("platform")?,
        source: row.string("source")?,
        mode,
        side_onehot: row.bool("side_onehot")?.unwrap_or(true),
        total_obs: row.count("total_obs", 0)?,
        total_act: row.count("total_act", 0)?,
        robot: row.string("robot")?,
        generator: match row.string("generator")? {
            Some(g) if g.is_empty() => return Err(row.err("generator", "must not be empty")),
            Some(g) => g,
            None => "mirror".to_owned(),
        },
        group_order: row.count("group_order", 1)?,
    })
}

/// First pass over unique names: `<kind>[i].name: duplicate name 'x' (also <kind>[j])`.
fn unique_names(file: &str, kind: &str, names: &[String]) -> Result<HashMap<String, usize>> {
    let mut index = HashMap::new();
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(VerifyError::spec(
                file,
                format!("{kind}[{i}].name"),
                "must not be empty",
            ));
        }
        if let Some(j) = index.insert(name.clone(), i) {
            return Err(VerifyError::spec(
                file,
                format!("{kind}[{i}].name"),
                format!("duplicate name '{name}' (also {kind}[{j}])"),
            ));
        }
    }
    Ok(index)
}

fn parse_joints(file: &str, rows: &[&Table]) -> Result<Vec<Joint>> {
    struct Raw {
        name: String,
        side: Side,
        flip: i8,
        to: String,
    }
    let mut raw = Vec::with_capacity(rows.len());
    for (i, t) in rows.iter().enumerate() {
        let row = Row::new(file, format!("joints[{i}]"), t);
        row.deny_unknown(&["name", "side", "flip", "to"])?;
        let name = row.required("name", row.string("name")?)?;
        let side = row.choice("side", &[("L", Side::L), ("R", Side::R), ("L+R", Side::LR)])?;
        let flip = match row.required("flip", row.int("flip")?)? {
            1 => 1,
            -1 => -1,
            other => return Err(row.err("flip", format!("must be 1 or -1, got {other}"))),
        };
        let to = row.required("to", row.string("to")?)?;
        raw.push(Raw {
            name,
            side,
            flip,
            to,
        });
    }
    let names: Vec<String> = raw.iter().map(|r| r.name.clone()).collect();
    let index = unique_names(file, "joints", &names)?;
    let mut target_of: HashMap<usize, usize> = HashMap::new();
    let mut joints = Vec::with_capacity(raw.len());
    for (i, r) in raw.into_iter().enumerate() {
        let field = format!("joints[{i}].to");
        let Some(&to) = index.get(&r.to) else {
            return Err(VerifyError::spec(
                file,
                field,
                format!("unknown joint '{}'", r.to),
            ));
        };
        if let Some(j) = target_of.insert(to, i) {
            return Err(VerifyError::spec(
                file,
                field,
                format!("'{}' is already the target of joints[{j}]", r.to),
            ));
        }
        joints.push(Joint {
            name: r.name,
            side: r.side,
            flip: r.flip,
            to,
        });
    }
    Ok(joints)
}

/// The `[[joints]]` rows of a table (a spec's or a robot file's), at most [`MAX_JOINTS`].
fn parse_joint_rows(file: &str, root: &Table) -> Result<Vec<Joint>> {
    let joint_rows = rows(file, root, "joints", true)?;
    if joint_rows.len() > MAX_JOINTS {
        return Err(VerifyError::spec(
            file,
            "joints",
            format!(
                "{} rows, more than the {MAX_JOINTS} a spec may list",
                joint_rows.len()
            ),
        ));
    }
    parse_joints(file, &joint_rows)
}

/// The file of the robot a spec names: `robots/<robot>.toml` in the spec's folder.
pub fn robot_file(spec_file: impl AsRef<Path>, robot: &str) -> PathBuf {
    spec_file
        .as_ref()
        .parent()
        .unwrap_or(Path::new(""))
        .join("robots")
        .join(format!("{robot}.toml"))
}

/// A robot's name: the stem of its file, ASCII letters, digits, `_`, `-` and `.`, not starting
/// with `.` (no path separators: the file stays in `robots/`).
fn is_robot_name(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphanumeric())
        && chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
}

/// A robot file, checked on its own: its joint table and the rows of its blocks, by name.
struct Robot {
    file: String,
    joints: Vec<Joint>,
    blocks: HashMap<String, Table>,
    /// The block names in file order (for messages).
    order: Vec<String>,
}

/// Reads the robot `name` of the spec `file`; a problem inside the robot file names that file.
fn load_robot(file: &str, name: &str) -> Result<Robot> {
    if !is_robot_name(name) {
        return Err(VerifyError::spec(
            file,
            "task.robot",
            format!(
                "'{name}' is not a robot name (letters, digits, '_', '-' and '.', not starting \
                 with '.': the stem of robots/<name>.toml)"
            ),
        ));
    }
    let path = robot_file(file, name);
    let rf = path.display().to_string();
    let meta = match std::fs::metadata(&path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let mut there: Vec<String> = std::fs::read_dir(path.parent().unwrap_or(Path::new("")))
                .map(|d| {
                    d.filter_map(|e| e.ok().map(|e| e.path()))
                        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                        .filter_map(|p| Some(p.file_stem()?.to_str()?.to_owned()))
                        .filter(|s| !s.starts_with('.'))
                        .collect()
                })
                .unwrap_or_default();
            there.sort();
            let listed = if there.is_empty() {
                String::new()
            } else {
                format!("; robots there: {}", there.join(", "))
            };
            return Err(VerifyError::spec(
                file,
                "task.robot",
                format!("robot file {rf} not found{listed}"),
            ));
        }
        Err(e) => return Err(io_error(&rf, format!("cannot read: {e}"))),
    };
    let bytes = read_bounded(&path, &rf, &meta)?;
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        VerifyError::spec(
            &rf,
            "file",
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.valid_up_to()
            ),
        )
    })?;
    let root: Table = toml::from_str(text).map_err(|e| toml_error(text, &rf, &e))?;
    if let Some(key) = root
        .keys()
        .find(|k| !["robot", "joints", "obs"].contains(&k.as_str()))
    {
        return Err(VerifyError::spec(
            &rf,
            key.as_str(),
            "unknown table; a robot file holds [robot], [[joints]] and [[obs]]",
        ));
    }
    let head = match root.get("robot") {
        None => return Err(VerifyError::spec(&rf, "robot", "missing table [robot]")),
        Some(Value::Table(t)) => Row::new(&rf, "robot".into(), t),
        Some(v) => {
            return Err(VerifyError::spec(
                &rf,
                "robot",
                format!("expected a table, got {}", describe(v)),
            ))
        }
    };
    head.deny_unknown(&["name", "description", "model"])?;
    let own = head.required("name", head.string("name")?)?;
    head.string("description")?;
    head.string("model")?;
    if own != name {
        return Err(VerifyError::spec(
            file,
            "task.robot",
            format!("{rf} is robot '{own}' (its robot.name), not '{name}'"),
        ));
    }
    let joints = parse_joint_rows(&rf, &root)?;
    let obs_rows = rows(&rf, &root, "obs", false)?;
    let (mut obs, to_names, index) = parse_obs(&rf, &obs_rows)?;
    // The blocks checked as a spec's would be, over the robot's joints and with no
    // known_inconsistencies: a robot's blocks are consistent.
    let mut alone = Spec {
        file: rf.clone(),
        task: Task {
            name: name.to_owned(),
            description: None,
            platform: None,
            source: None,
            mode: Mode::Symmetric,
            side_onehot: false,
            total_obs: None,
            total_act: None,
            robot: None,
            generator: "mirror".to_owned(),
            group_order: None,
        },
        joints,
        obs: Vec::new(),
        known_inconsistencies: Vec::new(),
        warnings: Vec::new(),
        robot_file: None,
        generators: Vec::new(),
    };
    resolve_dims(
        &mut alone,
        &mut obs,
        "a robot file lists no known_inconsistencies",
    )?;
    resolve_obs_to(&rf, &mut obs, &to_names, &index)?;
    let order: Vec<String> = obs.iter().map(|b| b.name.clone()).collect();
    let blocks = order
        .iter()
        .cloned()
        .zip(obs_rows.into_iter().cloned())
        .collect();
    Ok(Robot {
        file: rf,
        joints: alone.joints,
        blocks,
        order,
    })
}

/// The observation rows with each `use` row replaced by the robot's block of that name.
fn take_robot_blocks<'a>(
    file: &str,
    rows: &[&'a Table],
    robot: Option<&'a Robot>,
) -> Result<Vec<&'a Table>> {
    let mut out = Vec::with_capacity(rows.len());
    // block name -> the row that takes it, in row order
    let mut taken: Vec<(String, usize)> = Vec::new();
    for (i, t) in rows.iter().enumerate() {
        if !t.contains_key("use") {
            out.push(*t);
            continue;
        }
        let row = Row::new(file, format!("obs[{i}]"), t);
        if let Some(key) = t.keys().find(|k| k.as_str() != "use") {
            return Err(row.err(
                key,
                "not allowed beside use (the row is the robot's block, as the robot file defines it)",
            ));
        }
        let name = row.required("use", row.string("use")?)?;
        let Some(robot) = robot else {
            return Err(row.err(
                "use",
                format!("the spec names no robot (task.robot) to take block '{name}' from"),
            ));
        };
        let Some(block) = robot.blocks.get(&name) else {
            let have = if robot.order.is_empty() {
                "it defines no [[obs]] blocks".to_owned()
            } else {
                format!("its blocks: {}", robot.order.join(", "))
            };
            return Err(row.err(
                "use",
                format!("no block '{name}' in {} ({have})", robot.file),
            ));
        };
        if let Some((_, j)) = taken.iter().find(|(n, _)| *n == name) {
            return Err(row.err(
                "use",
                format!("block '{name}' of {} is already obs[{j}]", robot.file),
            ));
        }
        taken.push((name, i));
        out.push(block);
    }
    let Some(robot) = robot else { return Ok(out) };
    for (i, t) in rows.iter().enumerate() {
        if let (false, Some(Value::String(n))) = (t.contains_key("use"), t.get("name")) {
            if robot.blocks.contains_key(n) {
                return Err(VerifyError::spec(
                    file,
                    format!("obs[{i}].name"),
                    format!(
                        "'{n}' is a block of {}: take it with use = '{n}', or name this one otherwise",
                        robot.file
                    ),
                ));
            }
        }
    }
    // A block's partner comes with it, or M_s would map it out of the spec.
    for (name, i) in &taken {
        if let Some(Value::String(to)) = robot.blocks[name].get("to") {
            if !taken.iter().any(|(n, _)| n == to) {
                return Err(VerifyError::spec(
                    file,
                    format!("obs[{i}].use"),
                    format!(
                        "block '{name}' of {} maps to '{to}', which the spec does not take \
                         (add an [[obs]] row use = '{to}')",
                        robot.file
                    ),
                ));
            }
        }
    }
    Ok(out)
}

type ObsParse = (Vec<ObsBlock>, Vec<Option<String>>, HashMap<String, usize>);

fn parse_obs(file: &str, rows: &[&Table]) -> Result<ObsParse> {
    let mut blocks = Vec::with_capacity(rows.len().min(MAX_OBS_DIM));
    let mut to_names = Vec::with_capacity(rows.len().min(MAX_OBS_DIM));
    let mut total = 0usize;
    for (i, t) in rows.iter().enumerate() {
        let row = Row::new(file, format!("obs[{i}]"), t);
        row.deny_unknown(&["name", "dim", "kind", "joints", "flip", "flip_period", "to"])?;
        let name = row.required("name", row.string("name")?)?;
        let dim = row.required("dim", row.count("dim", 1)?)?;
        // The one-hot's two entries count too; the bound holds before anything is sized by `dim`.
        total = total.saturating_add(dim);
        if total > MAX_OBS_DIM - 2 {
            return Err(row.err(
                "dim",
                format!(
                    "{dim} brings the observation to {total} entries, more than the {} a spec may have",
                    MAX_OBS_DIM - 2
                ),
            ));
        }
        let kind = row.choice(
            "kind",
            &[
                ("intrinsic", Kind::Intrinsic),
                ("extrinsic", Kind::Extrinsic),
            ],
        )?;
        let joints = row.bool("joints")?.unwrap_or(false);
        let flip = row.index_list("flip")?;
        let flip_period = row.count("flip_period", 1)?;
        let to = row.string("to")?;
        if joints {
            for (key, present) in [
                ("flip", flip.is_some()),
                ("flip_period", flip_period.is_some()),
                ("to", to.is_some()),
            ] {
                if present {
                    return Err(row.err(
                        key,
                        "not allowed on a joint-indexed block (it follows the joint table's F and P)",
                    ));
                }
            }
        }
        blocks.push(ObsBlock {
            name,
            dim,
            printed_dim: dim,
            kind,
            joints,
            flip: flip.unwrap_or_default(),
            flip_period,
            to: None,
        });
        to_names.push(to);
    }
    let names: Vec<String> = blocks.iter().map(|b| b.name.clone()).collect();
    let index = unique_names(file, "obs", &names)?;
    Ok((blocks, to_names, index))
}

fn parse_known(
    file: &str,
    rows: &[&Table],
    block_index: &HashMap<String, usize>,
) -> Result<Vec<KnownInconsistency>> {
    let mut out: Vec<KnownInconsistency> = Vec::with_capacity(rows.len());
    for (i, t) in rows.iter().enumerate() {
        let row = Row::new(file, format!("known_inconsistencies[{i}]"), t);
        row.deny_unknown(&["field", "printed", "used", "note"])?;
        let field = row.required("field", row.string("field")?)?;
        let printed = row.required("printed", row.int("printed")?)?;
        let used = row.required("used", row.int("used")?)?;
        let note = row.string("note")?.unwrap_or_default();
        let target = match field.as_str() {
            "task.total_obs" => KnownField::TotalObs,
            "task.total_act" => KnownField::TotalAct,
            f => match f.strip_prefix("obs.").and_then(|r| r.strip_suffix(".dim")) {
                Some(block) => match block_index.get(block) {
                    Some(&b) => KnownField::ObsDim(b),
                    None => return Err(row.err("field", format!("unknown block '{block}' in '{f}'"))),
                },
                None => {
                    return Err(row.err(
                        "field",
                        format!(
                            "unknown field '{f}' \
                             (expected \"task.total_obs\", \"task.total_act\" or \"obs.<block>.dim\")"
                        ),
                    ))
                }
            },
        };
        if let Some(j) = out.iter().position(|k| k.target == target) {
            return Err(row.err(
                "field",
                format!("'{field}' is already listed in known_inconsistencies[{j}]"),
            ));
        }
        if printed == used {
            return Err(VerifyError::spec(
                file,
                format!("known_inconsistencies[{i}]"),
                format!("printed and used are both {printed}: nothing to reconcile"),
            ));
        }
        out.push(KnownInconsistency {
            field,
            target,
            printed,
            used,
            note,
        });
    }
    Ok(out)
}

/// `<file>: <field>: printed P, using U (<note>)`, the same line the Python reader writes.
fn known_warning(file: &str, k: &KnownInconsistency) -> String {
    let note = if k.note.is_empty() {
        "printed inconsistency".to_owned()
    } else {
        one_line(&k.note)
    };
    format!(
        "{file}: {}: printed {}, using {} ({note})",
        k.field, k.printed, k.used
    )
}

/// Applies `obs.<block>.dim` entries, checks joint-indexed dims and flip indices.
/// `unlisted`: why a joint-indexed dim other than the joint count is an error, in parentheses.
fn resolve_dims(spec: &mut Spec, obs: &mut [ObsBlock], unlisted: &str) -> Result<()> {
    let file = spec.file.clone();
    let n = spec.joints.len();
    for (i, k) in spec.known_inconsistencies.iter().enumerate() {
        let KnownField::ObsDim(b) = k.target else {
            continue;
        };
        let path = format!("known_inconsistencies[{i}]");
        let block = &mut obs[b];
        if k.printed != block.printed_dim as i64 {
            return Err(VerifyError::spec(
                &file,
                format!("{path}.printed"),
                format!("{} but obs[{b}].dim is {}", k.printed, block.printed_dim),
            ));
        }
        if !block.joints {
            return Err(VerifyError::spec(
                &file,
                format!("{path}.field"),
                format!(
                    "block '{}' is not joint-indexed: only a joint-indexed block's dim can differ from the one used",
                    block.name
                ),
            ));
        }
        if k.used != n as i64 {
            return Err(VerifyError::spec(
                &file,
                format!("{path}.used"),
                format!("{} but the joint list has {n} entries", k.used),
            ));
        }
        block.dim = k.used as usize;
    }
    // The printed dims are bounded in `parse_obs`; a joint-indexed block's used dim (the joint
    // count) may be larger, so the bound is checked again before anything is sized by the dims.
    let total = obs.iter().fold(0usize, |t, b| t.saturating_add(b.dim));
    if total > MAX_OBS_DIM - 2 {
        // only a used dim larger than the printed one raises the total: name the first
        let raised = spec
            .known_inconsistencies
            .iter()
            .position(|k| matches!(k.target, KnownField::ObsDim(_)) && k.used > k.printed);
        let field = raised.map_or("obs".to_owned(), |i| {
            format!("known_inconsistencies[{i}].used")
        });
        return Err(VerifyError::spec(
            &file,
            field,
            format!(
                "the used dims bring the observation to {total} entries, more than the {} a spec \
                 may have",
                MAX_OBS_DIM - 2
            ),
        ));
    }
    for (b, block) in obs.iter().enumerate() {
        if block.joints && block.dim != n {
            return Err(VerifyError::spec(
                &file,
                format!("obs[{b}].dim"),
                format!(
                    "joint-indexed block has dim {} but the joint list has {n} entries ({unlisted})",
                    block.dim
                ),
            ));
        }
        if let Some(p) = block.flip_period {
            if block.dim % p != 0 {
                return Err(VerifyError::spec(
                    &file,
                    format!("obs[{b}].flip_period"),
                    format!("dim {} is not a multiple of flip_period {p}", block.dim),
                ));
            }
        }
        check_flips(&file, &format!("obs[{b}].flip"), block, &block.flip)?;
    }
    Ok(())
}

/// A `flip` list of `block` (its own, or a generator's for it): every index inside the block's
/// `flip_period` (or its `dim` without one), none twice. `field` names the list.
fn check_flips(file: &str, field: &str, block: &ObsBlock, flip: &[usize]) -> Result<()> {
    let (limit, what) = match block.flip_period {
        Some(p) => (p, "flip_period"),
        None => (block.dim, "dim"),
    };
    // Range first: then `limit` (at most MAX_OBS_DIM) bounds the duplicate check's table.
    if let Some(&bad) = flip.iter().find(|&&i| i >= limit) {
        return Err(VerifyError::spec(
            file,
            field,
            format!("index {bad} out of range for {what} {limit}"),
        ));
    }
    let mut seen = vec![false; limit];
    if let Some(&dup) = flip
        .iter()
        .find(|&&i| std::mem::replace(&mut seen[i], true))
    {
        return Err(VerifyError::spec(
            file,
            field,
            format!("index {dup} listed twice"),
        ));
    }
    Ok(())
}

fn resolve_obs_to(
    file: &str,
    obs: &mut [ObsBlock],
    to_names: &[Option<String>],
    index: &HashMap<String, usize>,
) -> Result<()> {
    for (b, to) in to_names.iter().enumerate() {
        let Some(to) = to else { continue };
        let field = format!("obs[{b}].to");
        let Some(&t) = index.get(to) else {
            return Err(VerifyError::spec(
                file,
                field,
                format!("unknown block '{to}'"),
            ));
        };
        if obs[t].dim != obs[b].dim {
            return Err(VerifyError::spec(
                file,
                field,
                // The block this field names first, as the Python reader words it.
                format!(
                    "block '{}' has dim {}, '{}' has dim {}",
                    obs[t].name, obs[t].dim, obs[b].name, obs[b].dim
                ),
            ));
        }
        obs[b].to = Some(t);
    }
    // Like joints, two blocks may not map to the same block (a block without `to` maps to itself).
    let mut target_of: HashMap<usize, usize> = HashMap::new();
    for b in 0..obs.len() {
        let t = obs[b].to.unwrap_or(b);
        if let Some(j) = target_of.insert(t, b) {
            return Err(VerifyError::spec(
                file,
                format!("obs[{b}].to"),
                format!("'{}' is already the target of obs[{j}]", obs[t].name),
            ));
        }
    }
    Ok(())
}

fn check_totals(spec: &Spec) -> Result<()> {
    let file = spec.file.clone();
    let n = spec.joints.len();
    let sum: usize = spec.obs.iter().map(|b| b.dim).sum();
    let known = |t: KnownField| {
        spec.known_inconsistencies
            .iter()
            .enumerate()
            .find(|(_, k)| k.target == t)
            .map(|(i, k)| (i, k.clone()))
    };
    for (target, printed, actual, field, what) in [
        (
            KnownField::TotalObs,
            spec.task.total_obs,
            sum,
            "task.total_obs",
            format!("the blocks sum to {sum}"),
        ),
        (
            KnownField::TotalAct,
            spec.task.total_act,
            n,
            "task.total_act",
            format!("the joint list has {n} entries"),
        ),
    ] {
        match (known(target), printed) {
            (Some((i, _)), None) => {
                return Err(VerifyError::spec(
                    &file,
                    format!("known_inconsistencies[{i}].field"),
                    format!("{field} is not given in [task]"),
                ))
            }
            (Some((i, k)), Some(p)) => {
                let path = format!("known_inconsistencies[{i}]");
                if k.printed != p as i64 {
                    return Err(VerifyError::spec(
                        &file,
                        format!("{path}.printed"),
                        format!("{} but {field} is {p}", k.printed),
                    ));
                }
                if k.used != actual as i64 {
                    return Err(VerifyError::spec(
                        &file,
                        format!("{path}.used"),
                        format!("{} but {what}", k.used),
                    ));
                }
            }
            (None, Some(p)) if p != actual => {
                return Err(VerifyError::spec(
                    &file,
                    field,
                    format!("printed {p} but {what} (not listed in known_inconsistencies)"),
                ))
            }
            (None, _) => {}
        }
    }
    Ok(())
}

/// The `[[generators]]` rows of a spec whose joints and blocks are read and resolved.
fn parse_generators(
    spec: &Spec,
    rows: &[&Table],
    block_index: &HashMap<String, usize>,
) -> Result<Vec<Generator>> {
    let file = spec.file.as_str();
    let joint_index: HashMap<&str, usize> = spec
        .joints
        .iter()
        .enumerate()
        .map(|(j, joint)| (joint.name.as_str(), j))
        .collect();
    let mut out: Vec<Generator> = Vec::with_capacity(rows.len());
    for (g, t) in rows.iter().enumerate() {
        let row = Row::new(file, format!("generators[{g}]"), t);
        row.deny_unknown(&["name", "joints", "obs"])?;
        let name = row.required("name", row.string("name")?)?;
        if name.is_empty() {
            return Err(row.err("name", "must not be empty"));
        }
        if name == spec.task.generator {
            return Err(row.err(
                "name",
                format!("'{name}' is the name of the joint table's own generator (task.generator)"),
            ));
        }
        if let Some(j) = out.iter().position(|other| other.name == name) {
            return Err(row.err(
                "name",
                format!("duplicate name '{name}' (also generators[{j}])"),
            ));
        }
        let joint_rows = row.required("joints", table_list(&row, "joints")?)?;
        let joints = generator_joints(spec, &row, &joint_rows, &joint_index)?;
        let obs_rows = table_list(&row, "obs")?.unwrap_or_default();
        let obs = generator_obs(spec, &row, &obs_rows, block_index)?;
        out.push(Generator { name, joints, obs });
    }
    Ok(out)
}

/// The list of tables `row.key` (`generators[0].joints`), `None` when absent.
fn table_list<'a>(row: &Row<'a>, key: &str) -> Result<Option<Vec<&'a Table>>> {
    match row.t.get(key) {
        None => Ok(None),
        Some(Value::Array(items)) => items
            .iter()
            .enumerate()
            .map(|(k, v)| match v {
                Value::Table(t) => Ok(t),
                other => Err(VerifyError::spec(
                    row.file,
                    format!("{}[{k}]", row.field(key)),
                    format!("expected a table, got {}", describe(other)),
                )),
            })
            .collect::<Result<Vec<_>>>()
            .map(Some),
        Some(v) => Err(row.err(
            key,
            format!("expected a list of tables, got {}", describe(v)),
        )),
    }
}

/// A generator's joint rows, checked as `[[joints]]` rows are and each joint of the table listed
/// exactly once; returned in joint-table order.
fn generator_joints(
    spec: &Spec,
    generator: &Row,
    rows: &[&Table],
    index: &HashMap<&str, usize>,
) -> Result<Vec<Joint>> {
    let n = spec.joints.len();
    let list = generator.field("joints");
    // the row that lists each joint, and the row that maps to it
    let mut listed: Vec<Option<usize>> = vec![None; n];
    let mut target_of: Vec<Option<usize>> = vec![None; n];
    let mut joints: Vec<Option<Joint>> = vec![None; n];
    for (k, t) in rows.iter().enumerate() {
        let row = Row::new(generator.file, format!("{list}[{k}]"), t);
        row.deny_unknown(&["name", "side", "flip", "to"])?;
        let name = row.required("name", row.string("name")?)?;
        let Some(&j) = index.get(name.as_str()) else {
            return Err(row.err("name", format!("unknown joint '{name}'")));
        };
        row.claim("name", &mut listed[j], k, |prev| {
            format!("joint '{name}' is already listed in {list}[{prev}]")
        })?;
        let side = row.choice("side", &[("L", Side::L), ("R", Side::R), ("L+R", Side::LR)])?;
        let flip = match row.required("flip", row.int("flip")?)? {
            1 => 1,
            -1 => -1,
            other => return Err(row.err("flip", format!("must be 1 or -1, got {other}"))),
        };
        let to_name = row.required("to", row.string("to")?)?;
        let Some(&to) = index.get(to_name.as_str()) else {
            return Err(row.err("to", format!("unknown joint '{to_name}'")));
        };
        row.claim("to", &mut target_of[to], k, |prev| {
            format!("'{to_name}' is already the target of {list}[{prev}]")
        })?;
        joints[j] = Some(Joint {
            name,
            side,
            flip,
            to,
        });
    }
    if let Some(j) = listed.iter().position(Option::is_none) {
        return Err(VerifyError::spec(
            generator.file,
            list,
            format!(
                "joint '{}' is not listed (each joint of the table once)",
                spec.joints[j].name
            ),
        ));
    }
    Ok(joints.into_iter().flatten().collect())
}

/// A generator's block rows: every block that is not joint-indexed exactly once, its `flip`
/// checked against the block's dim (or `flip_period`) and its `to` against the blocks as
/// `[[obs]]` rows are; returned in block order, `None` for a joint-indexed block.
fn generator_obs(
    spec: &Spec,
    generator: &Row,
    rows: &[&Table],
    index: &HashMap<String, usize>,
) -> Result<Vec<Option<GeneratorBlock>>> {
    let blocks = &spec.obs;
    let list = generator.field("obs");
    let mut listed: Vec<Option<usize>> = vec![None; blocks.len()];
    let mut target_of: Vec<Option<usize>> = vec![None; blocks.len()];
    let mut out: Vec<Option<GeneratorBlock>> = vec![None; blocks.len()];
    for (k, t) in rows.iter().enumerate() {
        let path = format!("{list}[{k}]");
        let row = Row::new(generator.file, path.clone(), t);
        row.deny_unknown(&["name", "flip", "to"])?;
        let name = row.required("name", row.string("name")?)?;
        let Some(&b) = index.get(&name) else {
            return Err(row.err("name", format!("unknown block '{name}'")));
        };
        if blocks[b].joints {
            return Err(row.err(
                "name",
                format!(
                    "block '{name}' is joint-indexed: it follows the generator's joint rows and is \
                     not listed"
                ),
            ));
        }
        row.claim("name", &mut listed[b], k, |prev| {
            format!("block '{name}' is already listed in {list}[{prev}]")
        })?;
        let flip = row.index_list("flip")?.unwrap_or_default();
        check_flips(generator.file, &row.field("flip"), &blocks[b], &flip)?;
        let to = match row.string("to")? {
            None => None,
            Some(to_name) => {
                let Some(&to) = index.get(&to_name) else {
                    return Err(row.err("to", format!("unknown block '{to_name}'")));
                };
                if blocks[to].joints {
                    return Err(row.err(
                        "to",
                        format!(
                            "block '{to_name}' is joint-indexed (it maps by the generator's joint \
                             rows, to itself)"
                        ),
                    ));
                }
                if blocks[to].dim != blocks[b].dim {
                    // The block this field names first, as for an [[obs]] row's `to`.
                    return Err(row.err(
                        "to",
                        format!(
                            "block '{}' has dim {}, '{}' has dim {}",
                            blocks[to].name, blocks[to].dim, blocks[b].name, blocks[b].dim
                        ),
                    ));
                }
                Some(to)
            }
        };
        // As in [[obs]]: two blocks may not map to the same block (no `to` maps to itself).
        let target = to.unwrap_or(b);
        row.claim("to", &mut target_of[target], k, |prev| {
            format!(
                "'{}' is already the target of {list}[{prev}]",
                blocks[target].name
            )
        })?;
        out[b] = Some(GeneratorBlock { flip, to });
    }
    if let Some(b) = (0..blocks.len()).find(|&b| !blocks[b].joints && listed[b].is_none()) {
        return Err(VerifyError::spec(
            generator.file,
            list,
            format!(
                "block '{}' is not listed (each block that is not joint-indexed once)",
                blocks[b].name
            ),
        ));
    }
    Ok(out)
}

/// The side one-hot has |G| = 2^(1 + #generators) entries: with them the observation stays within
/// [`MAX_OBS_DIM`].
fn check_onehot_size(spec: &Spec) -> Result<()> {
    if !spec.task.side_onehot || spec.generators.is_empty() {
        return Ok(()); // the blocks are bounded with a two-entry one-hot already
    }
    let order = 1usize << (1 + spec.generators.len());
    let total = spec.obs.iter().map(|b| b.dim).sum::<usize>() + order;
    if total > MAX_OBS_DIM {
        return Err(VerifyError::spec(
            &spec.file,
            "generators",
            format!(
                "the one-hot's {order} entries bring the observation to {total} entries, more \
                 than the {MAX_OBS_DIM} a spec may have"
            ),
        ));
    }
    Ok(())
}
