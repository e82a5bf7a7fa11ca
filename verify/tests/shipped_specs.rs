//! Every spec shipped under `tasks/` and `tasks/paper/` parses and passes every static check.

mod common;

use std::path::PathBuf;

fn specs_in(dir: PathBuf) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new(); // a folder that does not exist yet has no specs
    };
    let mut out: Vec<PathBuf> = entries
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    out.sort();
    out
}

#[test]
fn every_shipped_spec_passes_all_static_checks() {
    let tasks = common::tasks_dir();
    let mut specs = specs_in(tasks.clone());
    specs.extend(specs_in(tasks.join("paper")));
    assert!(
        specs
            .iter()
            .any(|p| p.file_name().unwrap() == "toy-reach.toml"),
        "tasks/toy-reach.toml is missing"
    );
    let mut failures = Vec::new();
    for path in &specs {
        match verify::static_audit(path) {
            Err(e) => failures.push(e.to_string()),
            Ok(r) => {
                for c in r.checks.iter().filter(|c| !c.passed) {
                    failures.push(format!(
                        "{}: {}: residual {:e} > tolerance {:e}: {}",
                        path.display(),
                        c.name,
                        c.residual,
                        c.tolerance,
                        c.detail
                    ));
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} problem(s):\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn registry_name_matches_file_name() {
    let tasks = common::tasks_dir();
    let mut specs = specs_in(tasks.clone());
    specs.extend(specs_in(tasks.join("paper")));
    for path in specs {
        let s = verify::spec::load(&path).unwrap();
        let stem = path.file_stem().unwrap().to_str().unwrap();
        assert_eq!(s.task.name, stem, "{}: task.name", path.display());
    }
}
