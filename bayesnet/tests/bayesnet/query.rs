//! The `pipeline query` face: JSON shape, text rendering, errors.

use bayesnet::{Network, QueryReport, query_report_from_text};

fn asia() -> Network {
    Network::from_path(crate::common::fixture("asia.bif")).unwrap()
}

#[test]
fn json_has_exactly_the_documented_fields() {
    let net = asia();
    let r = query_report_from_text(&net, "lung", "xray=yes, smoke=yes").unwrap();
    let v: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
    let obj = v.as_object().unwrap();
    let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
    keys.sort();
    assert_eq!(keys, ["log_evidence", "probabilities", "states", "target"]);
    assert_eq!(v["target"], "lung");
    assert_eq!(v["states"], serde_json::json!(["yes", "no"]));
    let p: Vec<f64> = serde_json::from_value(v["probabilities"].clone()).unwrap();
    assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // Brute force: P(xray=yes, smoke=yes) and P(lung | ...).
    let joint = crate::common::brute_force_joint(&net);
    let ev = [
        (net.var_index("xray").unwrap(), 0),
        (net.var_index("smoke").unwrap(), 0),
    ];
    let (pe, post) =
        crate::common::brute_force_query(&net, &joint, &ev, &[net.var_index("lung").unwrap()]);
    assert!((v["log_evidence"].as_f64().unwrap() - pe.ln()).abs() < 1e-12);
    assert!((p[0] - post[0]).abs() < 1e-12);
    // The JSON reads back (the evidence, used only for the text, is not part of it).
    let back: QueryReport = serde_json::from_str(&r.to_json()).unwrap();
    assert_eq!(back.probabilities, r.probabilities);
    assert!(back.evidence.is_empty());
}

#[test]
fn text_rendering() {
    let net = asia();
    let r = query_report_from_text(&net, "tub", "asia=yes").unwrap();
    assert_eq!(
        r.to_text(),
        format!(
            "P(tub | asia=yes)\n  yes  0.050000\n  no   0.950000\nlog P(evidence) = {:.6}\n",
            0.01f64.ln()
        )
    );
    let r = query_report_from_text(&net, "asia", "").unwrap();
    assert!(r.to_text().starts_with("P(asia)\n"));
    assert_eq!(r.log_evidence, 0.0);
}

#[test]
fn errors_are_clear() {
    let net = asia();
    let msg = query_report_from_text(&net, "lungs", "")
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("'lungs'") && msg.contains("query target"),
        "{msg}"
    );
    let msg = query_report_from_text(&net, "lung", "smoke=maybe")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("valid states: yes, no"), "{msg}");
    // tub=yes forces either=yes, so either=no with tub=yes is impossible.
    let msg = query_report_from_text(&net, "lung", "tub=yes,either=no")
        .unwrap_err()
        .to_string();
    assert!(msg.contains("probability zero"), "{msg}");
}
