//! The three JSON files of a SAVN scene folder: parsing (strict, never panicking) and
//! writing in the exact text form Python's `json.dump` gives them.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::de::{Deserialize, Deserializer, MapAccess, Visitor};
use serde_json::Value;

use navmem_sim::{Action, NavScene, SceneObject, StateGraph, StateId, StateKey, VisibilityMap};

use crate::error::{DataError, Result};

/// Largest |grid index| accepted in a key (250 km): keeps key arithmetic overflow-free.
const MAX_GRID_INDEX: i32 = 1 << 20;

fn format_err(path: &Path, what: impl Into<String>) -> DataError {
    DataError::Format {
        path: path.to_path_buf(),
        what: what.into(),
    }
}

fn json_err(path: &Path, source: serde_json::Error) -> DataError {
    DataError::Json {
        path: path.to_path_buf(),
        cause: source,
    }
}

/// Parse a SAVN state key, also refusing positions too far out to step from safely.
pub fn parse_state_key(text: &str) -> std::result::Result<StateKey, String> {
    let k: StateKey = text
        .parse()
        .map_err(|e: navmem_sim::types::StateKeyError| e.reason)?;
    if k.pos.ix.abs() > MAX_GRID_INDEX || k.pos.iz.abs() > MAX_GRID_INDEX {
        return Err("position is out of range".into());
    }
    Ok(k)
}

/// The single action that leads from `from` to `to`, if any.
pub fn action_between(from: StateKey, to: StateKey) -> Option<Action> {
    if from == to {
        return None;
    }
    Action::MOVES
        .into_iter()
        .find(|&a| from.apply_unchecked(a) == to)
}

/// An AI2-THOR objectId `Type|x|y|z` (extra `|`-fields after z, as sliced objects
/// have, are allowed): the category and the position.
pub fn parse_object_id(id: &str) -> std::result::Result<(String, [f64; 3]), String> {
    let parts: Vec<&str> = id.split('|').collect();
    if parts.len() < 4 {
        return Err("expected Type|x|y|z".into());
    }
    let category = parts[0].trim();
    if category.is_empty() {
        return Err("the object type before the first '|' is empty".into());
    }
    let mut pos = [0.0; 3];
    for (k, (p, name)) in pos.iter_mut().zip(["x", "y", "z"]).enumerate() {
        let t = parts[k + 1];
        *p = t
            .trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("{name} {t:?} is not a number"))?;
    }
    Ok((category.to_string(), pos))
}

/// Parse `graph.json` (NetworkX `node_link_data` of a DiGraph) into a state graph whose
/// state ids follow the order of the nodes. `path` is only used in error messages.
///
/// Links may be under `"links"` (networkx 2.x/3.x) or `"edges"` (newer); their source
/// and target are node ids (or, as networkx 1.x wrote them, indices into the node list).
/// An edge's action is its `"action"` attribute when present, checked against the keys,
/// and otherwise derived from the two keys.
pub fn parse_graph(path: &Path, text: &str) -> Result<StateGraph> {
    let v: Value = serde_json::from_str(text).map_err(|e| json_err(path, e))?;
    let obj = v.as_object().ok_or_else(|| {
        format_err(
            path,
            "expected a JSON object (NetworkX node_link_data) at the top level",
        )
    })?;
    match obj.get("directed") {
        None | Some(Value::Bool(true)) => {}
        Some(Value::Bool(false)) => {
            return Err(format_err(
                path,
                "\"directed\" is false: SAVN's state graph is a NetworkX DiGraph",
            ))
        }
        Some(other) => {
            return Err(format_err(
                path,
                format!("\"directed\" must be true or false, not {other}"),
            ))
        }
    }
    let nodes = obj
        .get("nodes")
        .ok_or_else(|| format_err(path, "no \"nodes\" list"))?
        .as_array()
        .ok_or_else(|| format_err(path, "\"nodes\" is not a list"))?;
    let mut keys: Vec<StateKey> = Vec::with_capacity(nodes.len());
    let mut by_key: HashMap<StateKey, StateId> = HashMap::with_capacity(nodes.len());
    let mut by_text: HashMap<&str, StateId> = HashMap::with_capacity(nodes.len());
    for (i, n) in nodes.iter().enumerate() {
        let id = n
            .as_object()
            .ok_or_else(|| format_err(path, format!("node {i} is not an object {{\"id\": ...}}")))?
            .get("id")
            .ok_or_else(|| format_err(path, format!("node {i} has no \"id\"")))?;
        let text = id.as_str().ok_or_else(|| DataError::BadKey {
            path: path.to_path_buf(),
            key: id.to_string(),
            reason: "a node id must be a string x|z|rotation|horizon".into(),
        })?;
        let key = parse_state_key(text).map_err(|reason| DataError::BadKey {
            path: path.to_path_buf(),
            key: text.to_string(),
            reason,
        })?;
        let sid = i as StateId;
        if by_key.insert(key, sid).is_some() {
            return Err(DataError::DuplicateNode {
                path: path.to_path_buf(),
                key: text.to_string(),
            });
        }
        by_text.insert(text, sid);
        keys.push(key);
    }
    let links = match (obj.get("links"), obj.get("edges")) {
        (Some(l), _) => l,
        (None, Some(e)) => e,
        (None, None) => {
            return Err(format_err(
                path,
                "no \"links\" (networkx 2.x/3.x) or \"edges\" list",
            ))
        }
    }
    .as_array()
    .ok_or_else(|| format_err(path, "the links/edges entry is not a list"))?;

    // A link end as written, and the state it names (if any).
    let end_text = |v: &Value| -> String {
        match v {
            Value::String(s) => s.clone(),
            other => other.to_string(),
        }
    };
    let resolve = |v: &Value| -> Option<StateId> {
        match v {
            Value::String(s) => by_text.get(s.as_str()).copied().or_else(|| {
                parse_state_key(s)
                    .ok()
                    .and_then(|k| by_key.get(&k).copied())
            }),
            // networkx 1.x wrote link ends as indices into the node list.
            Value::Number(n) => n
                .as_u64()
                .filter(|&i| (i as usize) < keys.len())
                .map(|i| i as StateId),
            _ => None,
        }
    };

    let mut transitions = Vec::with_capacity(links.len());
    let mut out_edges: HashMap<(StateId, usize), StateId> = HashMap::new();
    for (j, l) in links.iter().enumerate() {
        let lo = l
            .as_object()
            .ok_or_else(|| format_err(path, format!("link {j} is not an object")))?;
        let (Some(sv), Some(tv)) = (lo.get("source"), lo.get("target")) else {
            return Err(format_err(
                path,
                format!("link {j} lacks \"source\" or \"target\""),
            ));
        };
        let (from, to) = (end_text(sv), end_text(tv));
        let unknown = |which: &str| DataError::UnknownNode {
            path: path.to_path_buf(),
            from: from.clone(),
            to: to.clone(),
            unknown: which.to_string(),
        };
        let s = resolve(sv).ok_or_else(|| unknown(&from))?;
        let t = resolve(tv).ok_or_else(|| unknown(&to))?;
        let (ks, kt) = (keys[s as usize], keys[t as usize]);
        let bad = |reason: String| DataError::BadEdge {
            path: path.to_path_buf(),
            from: from.clone(),
            to: to.clone(),
            reason,
        };
        let action = match lo.get("action") {
            None | Some(Value::Null) => action_between(ks, kt)
                .ok_or_else(|| bad("no single action (MoveAhead, RotateLeft, RotateRight, LookUp, LookDown) leads from one state to the other".into()))?,
            Some(Value::String(a)) => {
                let act: Action = a.parse().map_err(|e: String| bad(e))?;
                if act == Action::Done || ks.apply_unchecked(act) != kt || ks == kt {
                    return Err(bad(format!("action {act} does not lead from one state to the other")));
                }
                act
            }
            Some(other) => return Err(bad(format!("\"action\" must be an action name, not {other}"))),
        };
        // Multigraphs may repeat an edge; the graph keeps one transition per action.
        if out_edges.insert((s, action.index()), t).is_none() {
            transitions.push((s, action, t));
        }
    }
    Ok(StateGraph::from_transitions(keys, transitions))
}

/// One point of `grid.json`, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridPoint {
    /// Horizontal position x in metres.
    pub x: f64,
    /// Height in metres (AI2-THOR's y, up).
    pub y: f64,
    /// Horizontal position z in metres.
    pub z: f64,
}

/// Parse `grid.json`: a list of `{"x":..,"y":..,"z":..}` on the 0.25 m grid.
pub fn parse_grid(path: &Path, text: &str) -> Result<Vec<GridPoint>> {
    let v: Value = serde_json::from_str(text).map_err(|e| json_err(path, e))?;
    let list = v
        .as_array()
        .ok_or_else(|| format_err(path, "expected a list of {\"x\", \"y\", \"z\"} points"))?;
    let mut out = Vec::with_capacity(list.len());
    for (i, p) in list.iter().enumerate() {
        let coord = |c: &str| -> Result<f64> {
            p.get(c)
                .and_then(Value::as_f64)
                .filter(|v| v.is_finite())
                .ok_or_else(|| format_err(path, format!("point {i} ({p}) has no numeric {c:?}")))
        };
        let (x, y, z) = (coord("x")?, coord("y")?, coord("z")?);
        let on_grid = |v: f64| {
            let q = v / navmem_sim::types::GRID_STEP as f64;
            (q - q.round()).abs() < 0.05 && q.abs() < MAX_GRID_INDEX as f64
        };
        if !on_grid(x) || !on_grid(z) {
            return Err(format_err(
                path,
                format!("point {i} ({p}) is not on the 0.25 m grid"),
            ));
        }
        out.push(GridPoint { x, y, z });
    }
    Ok(out)
}

/// A JSON object's entries in file order (objects' indices follow the file).
struct Entries(Vec<(String, Value)>);

impl<'de> Deserialize<'de> for Entries {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Entries;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a JSON object {objectId: [state keys]}")
            }
            fn visit_map<M: MapAccess<'de>>(
                self,
                mut m: M,
            ) -> std::result::Result<Entries, M::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = m.next_entry::<String, Value>()? {
                    out.push((k, v));
                }
                Ok(Entries(out))
            }
        }
        d.deserialize_map(V)
    }
}

/// Parse `visible_object_map.json` against the scene's graph: the objects (in file
/// order) and, for each state, the objects visible from it.
pub fn parse_visible_object_map(
    path: &Path,
    text: &str,
    graph: &StateGraph,
) -> Result<(Vec<SceneObject>, VisibilityMap)> {
    let entries: Entries = serde_json::from_str(text).map_err(|e| json_err(path, e))?;
    let mut objects = Vec::with_capacity(entries.0.len());
    let mut per_state: Vec<Vec<u32>> = vec![Vec::new(); graph.len()];
    let mut seen: HashMap<&str, ()> = HashMap::new();
    for (i, (oid, states)) in entries.0.iter().enumerate() {
        let bad_id = |reason: String| DataError::BadObjectId {
            path: path.to_path_buf(),
            object_id: oid.clone(),
            reason,
        };
        let (category, _) = parse_object_id(oid).map_err(bad_id)?;
        if seen.insert(oid.as_str(), ()).is_some() {
            return Err(bad_id("the objectId appears twice".into()));
        }
        let list = states
            .as_array()
            .ok_or_else(|| bad_id(format!("expected a list of state keys, not {states}")))?;
        for s in list {
            let bad_state = |key: String, reason: String| DataError::BadVisibleState {
                path: path.to_path_buf(),
                object_id: oid.clone(),
                key,
                reason,
            };
            let text = s
                .as_str()
                .ok_or_else(|| bad_state(s.to_string(), "a state key must be a string".into()))?;
            let key = parse_state_key(text).map_err(|r| bad_state(text.to_string(), r))?;
            let sid = graph
                .id(&key)
                .ok_or_else(|| bad_state(text.to_string(), "not a node of graph.json".into()))?;
            per_state[sid as usize].push(i as u32);
        }
        objects.push(SceneObject {
            object_id: oid.clone(),
            category,
        });
    }
    Ok((objects, VisibilityMap::from_per_state(per_state)))
}

/// A JSON string literal as Python's `json.dump` writes it (ASCII, escaped).
fn py_str(out: &mut String, s: &str) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 || (c as u32) > 0x7e => {
                let mut buf = [0u16; 2];
                for u in c.encode_utf16(&mut buf) {
                    let _ = write!(out, "\\u{u:04x}");
                }
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

/// A float as Python's `repr` writes it (shortest round-trip, always with a '.' or 'e').
fn py_float(out: &mut String, v: f64) {
    out.push_str(&serde_json::to_string(&v).unwrap_or_else(|_| "NaN".into()));
}

/// `graph.json` text: `json.dump(networkx.node_link_data(G), f)` of the state graph.
pub fn graph_json(graph: &StateGraph) -> String {
    let mut out = String::with_capacity(graph.len() * 120);
    out.push_str("{\"directed\": true, \"multigraph\": false, \"graph\": {}, \"nodes\": [");
    for (i, k) in graph.keys().iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"id\": ");
        py_str(&mut out, &k.to_string());
        out.push('}');
    }
    out.push_str("], \"links\": [");
    let mut first = true;
    for s in 0..graph.len() as StateId {
        let from = graph.key(s).to_string();
        for (_, t) in graph.successors(s) {
            if !first {
                out.push_str(", ");
            }
            first = false;
            out.push_str("{\"source\": ");
            py_str(&mut out, &from);
            out.push_str(", \"target\": ");
            py_str(&mut out, &graph.key(t).to_string());
            out.push('}');
        }
    }
    out.push_str("]}");
    out
}

/// The agent's body height AI2-THOR reports in `grid.json` (our rooms have no agent y).
pub const AGENT_Y: f64 = 0.9009995460510254;

/// `grid.json` text: the reachable positions.
pub fn grid_json(graph: &StateGraph) -> String {
    let mut out = String::from("[");
    for (i, p) in graph.positions().iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        out.push_str("{\"x\": ");
        py_float(&mut out, p.x() as f64);
        out.push_str(", \"y\": ");
        py_float(&mut out, AGENT_Y);
        out.push_str(", \"z\": ");
        py_float(&mut out, p.z() as f64);
        out.push('}');
    }
    out.push(']');
    out
}

/// `visible_object_map.json` text: every object seen from at least one state, with the
/// states it is visible from, in state order. An object seen from no state is left out, as
/// in SAVN's own data: SAVN's episode set-up looks for a shortest path to every object the
/// file lists and fails on one with no state ([`parse_visible_object_map`] reads both).
pub fn visible_object_map_json(nav: &NavScene) -> String {
    let mut seen_from: Vec<Vec<StateId>> = vec![Vec::new(); nav.objects.len()];
    for s in 0..nav.graph.len() as StateId {
        for &o in nav.visibility.visible(s) {
            if let Some(v) = seen_from.get_mut(o as usize) {
                v.push(s);
            }
        }
    }
    let mut out = String::from("{");
    let seen = nav
        .objects
        .iter()
        .zip(&seen_from)
        .filter(|(_, s)| !s.is_empty());
    for (i, (obj, states)) in seen.enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        py_str(&mut out, &obj.object_id);
        out.push_str(": [");
        for (j, &s) in states.iter().enumerate() {
            if j > 0 {
                out.push_str(", ");
            }
            py_str(&mut out, &nav.graph.key(s).to_string());
        }
        out.push(']');
    }
    out.push('}');
    out
}
