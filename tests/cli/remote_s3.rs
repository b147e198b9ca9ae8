//! End to end against a real S3-compatible server on 127.0.0.1 (moto's server from PyPI,
//! started through `ci/remote-servers.sh`): the paper pushed from one clone to
//! `s3://cache/paper`, pulled into another that then executes nothing and verifies; a
//! read-through run; and an object damaged on the server, refused and recomputed.
//! `#[ignore]`d, as it needs moto: `bash ci/remote-servers.sh install`, then `cargo test
//! --release --test cli remote_s3:: -- --ignored` (`.ci/run` does both).

use crate::common::{clone_of, paper};
use testsupport::servers::{self, Kind};

fn n(v: &serde_json::Value) -> u64 {
    v.as_u64()
        .unwrap_or_else(|| panic!("expected a count, found {v}"))
}

#[test]
#[ignore = "needs moto[server] (bash ci/remote-servers.sh install); run with --ignored"]
fn the_paper_round_trips_through_an_s3_compatible_server() {
    let Some(server) = servers::start(Kind::S3) else {
        return;
    };
    let url = server.url();
    let a = paper();
    let run = a.ok(&["--json", "run", "-j", "2"]).json();
    let instances = n(&run["executed"]) + n(&run["cached"]);

    let p = server
        .expect(&a, &["--json", "push", "--remote", &url], 0)
        .json();
    assert_eq!(p["complete"], true, "{p}");
    // Instances with equal keys share one entry (see remote_http).
    assert_eq!(
        n(&p["entries"]["transferred"]),
        crate::remote_http::run_entries(&a)
    );
    assert!(crate::remote_http::run_entries(&a) <= instances);
    assert_eq!(p["objects"]["transferred"], p["objects"]["total"]);
    eprintln!(
        "push of the paper to S3: {} objects, {} entries, {} bytes, {:.2} s",
        p["objects"]["total"], p["entries"]["total"], p["bytes"], p["seconds"]
    );
    let again = server
        .expect(&a, &["--json", "push", "--remote", &url], 0)
        .json();
    assert_eq!(n(&again["objects"]["transferred"]), 0, "{again}");

    let b = clone_of(&a);
    let pulled = server
        .expect(&b, &["--json", "pull", "--remote", &url], 0)
        .json();
    assert_eq!(pulled["complete"], true, "{pulled}");
    assert_eq!(pulled["bytes"], p["bytes"]);
    eprintln!(
        "pull of the paper from S3: {} objects, {} entries, {} bytes, {:.2} s",
        pulled["objects"]["total"], pulled["entries"]["total"], pulled["bytes"], pulled["seconds"]
    );
    let rerun = b.ok(&["--json", "run", "-j", "2"]).json();
    assert_eq!(n(&rerun["executed"]), 0);
    b.ok(&["verify"]);
    assert_eq!(b.read("pipeline.lock"), a.read("pipeline.lock"));

    // Read-through from S3 into a third clone, with one object damaged on the server
    // (overwritten with boto3, which moto[server] brings).
    let path = a
        .ok(&[
            "show",
            "fig9_trial[error_rate=0.1,trial=7].result",
            "--path",
        ])
        .stdout;
    let p = std::path::Path::new(path.trim());
    let hex = format!(
        "{}{}",
        p.parent().unwrap().file_name().unwrap().to_string_lossy(),
        p.file_name().unwrap().to_string_lossy()
    );
    let put = std::process::Command::new("python3")
        .arg("-c")
        .arg(format!(
            "import boto3; boto3.client('s3', endpoint_url='http://127.0.0.1:{}', \
             aws_access_key_id='test', aws_secret_access_key='test', region_name='us-east-1')\
             .put_object(Bucket='cache', Key='paper/cas/{hex}', Body=b'{{\"damaged\": true}}\\n')",
            server.port
        ))
        .output()
        .unwrap();
    assert!(
        put.status.success(),
        "{}",
        String::from_utf8_lossy(&put.stderr)
    );
    let c = clone_of(&a);
    let r = server
        .expect(&c, &["--json", "run", "-j", "2", "--remote", &url], 0)
        .json();
    let rt = &r["remote"];
    assert_eq!(n(&r["executed"]), 1, "{rt}");
    // One lookup per run-cache entry (instances with equal keys share one), one refused.
    let entries = crate::remote_http::run_entries(&a);
    assert_eq!(n(&rt["looked_up"]), entries, "{rt}");
    assert_eq!(n(&rt["hits"]), entries - 1, "{rt}");
    let refused = rt["refused"][0].as_str().unwrap();
    assert!(
        refused.contains("fig9_trial[error_rate=0.1,trial=7].result"),
        "{refused}"
    );
    c.ok(&["verify"]);
    assert_eq!(c.read("pipeline.lock"), a.read("pipeline.lock"));
}
