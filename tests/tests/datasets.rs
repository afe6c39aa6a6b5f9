//! Every committed dataset CSV parses and follows the protocol of docs/datasets.md.

use caster_scenario::parse_object;
use std::fs;
use std::path::{Path, PathBuf};

const HEADER: &str = "t,leg,fx,fy,x,y,theta,robot_x,robot_y,robot_theta";

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn every_committed_csv_follows_the_protocol() {
    let mut checked = 0;
    for object in ["walker", "blue_chair", "gray_chair", "rack"] {
        let spec_path = root().join("scenarios/objects").join(format!("{object}.toml"));
        let text = fs::read_to_string(&spec_path).expect("object file");
        let spec = parse_object(&text, object).expect("valid object");
        for (split, count) in [("train", 50), ("test", 20)] {
            let dir = root().join("datasets").join(object).join(split);
            let mut files: Vec<_> = fs::read_dir(&dir)
                .expect("split folder")
                .map(|e| e.expect("entry").path())
                .collect();
            files.sort();
            assert_eq!(files.len(), count, "{}", dir.display());
            for path in files {
                let csv = fs::read_to_string(&path).expect("readable");
                let mut lines = csv.lines();
                assert_eq!(lines.next(), Some(HEADER), "{}", path.display());
                let mut prev_t: Option<f64> = None;
                let mut legs = std::collections::BTreeSet::new();
                for (n, line) in lines.enumerate() {
                    let v: Vec<f64> = line
                        .split(',')
                        .map(|f| {
                            f.parse()
                                .unwrap_or_else(|_| panic!("{}:{}: `{f}`", path.display(), n + 2))
                        })
                        .collect();
                    assert_eq!(v.len(), 10, "{}:{}", path.display(), n + 2);
                    assert!(v.iter().all(|x| x.is_finite()), "{}:{}", path.display(), n + 2);
                    if let Some(p) = prev_t {
                        assert!(
                            (v[0] - p - 0.1_f64).abs() < 1e-6,
                            "{}:{}: t step",
                            path.display(),
                            n + 2
                        );
                    } else {
                        assert_eq!(v[0], 0.0);
                    }
                    prev_t = Some(v[0]);
                    legs.insert(v[1] as usize);
                }
                let duration = prev_t.expect("rows");
                assert!(
                    (5.0 - 1e-6..=15.0 + 1e-6).contains(&duration),
                    "{}: {duration} s",
                    path.display()
                );
                assert_eq!(legs.len(), 1, "{}: one leg per trial", path.display());
                let leg = *legs.first().expect("one");
                assert!(
                    spec.legs.get(leg).is_some_and(|l| l.graspable),
                    "{}: leg {leg}",
                    path.display()
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 280);
}

#[test]
fn datasets_stay_small() {
    fn size(p: &Path) -> u64 {
        if p.is_dir() {
            fs::read_dir(p)
                .expect("dir")
                .map(|e| size(&e.expect("entry").path()))
                .sum()
        } else {
            fs::metadata(p).map_or(0, |m| m.len())
        }
    }
    let bytes = size(&root().join("datasets"));
    assert!(bytes < 10_000_000, "datasets/ is {bytes} bytes");
}
