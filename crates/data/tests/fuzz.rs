//! Random and mutated JSON fed to the graph.json / visible_object_map.json parsers:
//! they return Ok or Err, never panic (a panic fails the proptest run).

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use serde_json::{json, Value};

use navmem_data::{parse_graph, parse_visible_object_map};
use navmem_sim::{Action, StateGraph, StateId};

const CASES: u32 = 3000;

const GRAPH: &str = r#"{"directed": true, "multigraph": false, "graph": {}, "nodes": [{"id": "0.00|0.00|0|0"}, {"id": "0.00|0.00|0|30"}, {"id": "0.00|0.00|45|0"}, {"id": "0.00|0.25|0|0"}], "links": [{"source": "0.00|0.00|0|0", "target": "0.00|0.00|0|30"}, {"source": "0.00|0.00|0|0", "target": "0.00|0.00|45|0"}, {"source": "0.00|0.00|0|0", "target": "0.00|0.25|0|0"}, {"source": "0.00|0.00|0|30", "target": "0.00|0.00|0|0"}, {"source": "0.00|0.00|45|0", "target": "0.00|0.00|0|0"}]}"#;
const VISIBLE: &str = r#"{"Fridge|-01.88|+00.91|+02.40": ["0.00|0.25|0|0"], "Mug|+00.10|+00.90|+00.50": ["0.00|0.00|0|30", "0.00|0.25|0|0"]}"#;

fn base_graph() -> StateGraph {
    parse_graph(Path::new("graph.json"), GRAPH).unwrap()
}

/// Exercise a parsed graph the way a task does.
fn use_graph(g: &StateGraph) {
    for s in 0..g.len() as StateId {
        for a in Action::ALL {
            let st = g.step(s, a);
            assert!((st.state as usize) < g.len());
        }
    }
    if !g.is_empty() {
        let d = g.distances_to(&[0]);
        for s in 0..g.len() as StateId {
            let _ = g.shortest_path(s, &d);
        }
    }
}

/// Strings that look like state keys, objectIds, or nothing in particular.
fn key_text() -> impl Strategy<Value = String> {
    let coord = prop_oneof![
        (-8i32..8).prop_map(|i| format!("{:.2}", i as f64 * 0.25)),
        Just("1e308".to_string()),
        Just("-0".to_string()),
        Just("nan".to_string()),
        "[-+0-9.e]{0,6}",
    ];
    let rot = prop_oneof![
        (0u32..8).prop_map(|r| (r * 45).to_string()),
        Just("90.0".to_string()),
        "[-0-9.]{0,4}"
    ];
    let hor = prop_oneof![
        Just("0".to_string()),
        Just("30".to_string()),
        "[-0-9.]{0,3}"
    ];
    prop_oneof![
        4 => (coord.clone(), coord, rot, hor).prop_map(|(x, z, r, h)| format!("{x}|{z}|{r}|{h}")),
        1 => "[-0-9.|a-zA-Z+]{0,24}",
    ]
}

fn object_id() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => ("[A-Z][a-z]{0,8}", -300i32..300, -300i32..300, -300i32..300)
            .prop_map(|(t, x, y, z)| format!("{t}|{:+06.2}|{:+06.2}|{:+06.2}", x as f64 / 100.0, y as f64 / 100.0, z as f64 / 100.0)),
        1 => "[-0-9.|a-zA-Z+]{0,24}",
    ]
}

/// Arbitrary JSON, biased towards the field names the parsers look at.
fn arb_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(|i| json!(i)),
        any::<f64>().prop_map(|f| json!(f)),
        (0u64..10).prop_map(|i| json!(i)),
        key_text().prop_map(Value::String),
    ];
    let field = prop_oneof![
        Just("directed".to_string()),
        Just("multigraph".to_string()),
        Just("nodes".to_string()),
        Just("links".to_string()),
        Just("edges".to_string()),
        Just("id".to_string()),
        Just("source".to_string()),
        Just("target".to_string()),
        Just("action".to_string()),
        object_id(),
    ];
    leaf.prop_recursive(5, 64, 8, move |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..8).prop_map(Value::Array),
            prop::collection::vec((field.clone(), inner), 0..8)
                .prop_map(|kv| Value::Object(kv.into_iter().collect())),
        ]
    })
}

/// A graph.json-shaped document with random keys, links and actions.
fn graph_like() -> impl Strategy<Value = String> {
    let action = prop_oneof![
        3 => Just(None),
        1 => prop::sample::select(vec!["MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown", "Done", "Fly"]).prop_map(|a| Some(a.to_string())),
    ];
    (
        prop::collection::vec(key_text(), 0..12),
        prop::collection::vec((0usize..14, 0usize..14, action, any::<bool>()), 0..24),
        prop::sample::select(vec!["links", "edges"]),
    )
        .prop_map(|(nodes, links, field)| {
            let node_vals: Vec<Value> = nodes.iter().map(|k| json!({ "id": k })).collect();
            let end = |i: usize, as_index: bool| -> Value {
                if as_index {
                    json!(i)
                } else {
                    nodes.get(i).map(|k| json!(k)).unwrap_or(json!("0.00|9.00|0|0"))
                }
            };
            let link_vals: Vec<Value> = links
                .iter()
                .map(|(s, t, a, idx)| {
                    let mut l = json!({"source": end(*s, *idx), "target": end(*t, *idx)});
                    if let Some(a) = a {
                        l["action"] = json!(a);
                    }
                    l
                })
                .collect();
            json!({"directed": true, "multigraph": false, "graph": {}, "nodes": node_vals, field: link_vals}).to_string()
        })
}

/// A valid text with random edits: byte replacements, insertions, deletions, truncation.
fn mutated(base: &'static str) -> impl Strategy<Value = String> {
    let edit = (
        any::<prop::sample::Index>(),
        0u8..4,
        prop::sample::select(b"{}[]\":,|.-0123456789 ae\\".to_vec()),
    );
    (
        prop::collection::vec(edit, 1..8),
        any::<prop::sample::Index>(),
        any::<bool>(),
    )
        .prop_map(move |(edits, cut, truncate)| {
            let mut b: Vec<u8> = base.as_bytes().to_vec();
            for (at, op, c) in edits {
                if b.is_empty() {
                    break;
                }
                let i = at.index(b.len());
                match op {
                    0 => b[i] = c,
                    1 => b.insert(i, c),
                    2 => {
                        b.remove(i);
                    }
                    _ => {
                        // Duplicate a slice (repeats keys, nodes, links).
                        let j = (i + 40).min(b.len());
                        let piece = b[i..j].to_vec();
                        b.splice(i..i, piece);
                    }
                }
            }
            if truncate && !b.is_empty() {
                b.truncate(cut.index(b.len()));
            }
            String::from_utf8_lossy(&b).into_owned()
        })
}

fn vis_like() -> impl Strategy<Value = String> {
    let states = prop::collection::vec(
        prop_oneof![
            3 => prop::sample::select(vec!["0.00|0.00|0|0", "0.00|0.00|0|30", "0.00|0.00|45|0", "0.00|0.25|0|0"]).prop_map(|s| json!(s)),
            2 => key_text().prop_map(|s| json!(s)),
            1 => any::<i32>().prop_map(|i| json!(i)),
        ],
        0..6,
    );
    prop::collection::vec((object_id(), states), 0..6).prop_map(|entries| {
        // Written by hand so duplicate objectIds survive.
        let body: Vec<String> = entries
            .iter()
            .map(|(k, v)| format!("{}: {}", json!(k), Value::Array(v.clone())))
            .collect();
        format!("{{{}}}", body.join(", "))
    })
}

fn run<S: Strategy>(name: &str, strategy: S, check: impl Fn(S::Value)) -> usize
where
    S::Value: std::fmt::Debug,
{
    let count = AtomicUsize::new(0);
    let mut runner = TestRunner::new(Config {
        cases: CASES,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&strategy, |v| {
            count.fetch_add(1, Ordering::Relaxed);
            check(v);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let n = count.load(Ordering::Relaxed);
    println!("{name}: {n} cases");
    n
}

fn check_graph_text(text: String) {
    let base = base_graph();
    match parse_graph(Path::new("graph.json"), &text) {
        Ok(g) => {
            use_graph(&g);
            let _ = parse_visible_object_map(Path::new("visible_object_map.json"), VISIBLE, &g);
        }
        Err(e) => assert!(e.to_string().contains("graph.json"), "{e}"),
    }
    let _ = parse_visible_object_map(Path::new("visible_object_map.json"), &text, &base);
}

fn check_vis_text(text: String) {
    let g = base_graph();
    match parse_visible_object_map(Path::new("visible_object_map.json"), &text, &g) {
        Ok((objects, vis)) => {
            assert_eq!(vis.len(), g.len());
            for s in 0..g.len() as StateId {
                assert!(vis.visible(s).iter().all(|&o| (o as usize) < objects.len()));
            }
        }
        Err(e) => assert!(e.to_string().contains("visible_object_map.json"), "{e}"),
    }
    let _ = parse_graph(Path::new("graph.json"), &text);
}

#[test]
fn parsers_never_panic_on_random_or_mutated_json() {
    let mut total = 0;
    total += run("random JSON values", arb_json(), |v| {
        let t = v.to_string();
        check_graph_text(t.clone());
        check_vis_text(t);
    });
    total += run("graph-shaped documents", graph_like(), check_graph_text);
    total += run("mutated graph.json", mutated(GRAPH), check_graph_text);
    total += run(
        "visible_object_map-shaped documents",
        vis_like(),
        check_vis_text,
    );
    total += run(
        "mutated visible_object_map.json",
        mutated(VISIBLE),
        check_vis_text,
    );
    println!("parser fuzz: {total} cases in all, no panic");
    assert_eq!(total, 5 * CASES as usize);
}
