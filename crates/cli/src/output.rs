//! What every command writes to the terminal besides its own text: its `--json` output,
//! and the line that opens the text output of a run that read the simulator's truth.

/// Print a JSON value, pretty (the `--json` output of every command).
pub(crate) fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string_pretty(v).expect("JSON value serialises")
    );
}

/// The first line of the text output of a run of `agent` that read the simulator's truth
/// through `labels` (`privileged_labels`).
pub(crate) fn privileged_line(agent: &str, labels: &[impl AsRef<str>]) -> String {
    let read: Vec<&str> = labels.iter().map(AsRef::as_ref).collect();
    format!(
        "PRIVILEGED: {agent} reads the simulator's truth ({}): a diagnostic, not a navigation result",
        read.join(", ")
    )
}
