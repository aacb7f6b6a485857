//! What every command writes to the terminal besides its text: its `--json` output.

/// Print a JSON value, pretty (the `--json` output of every command).
pub(crate) fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string_pretty(v).expect("JSON value serialises")
    );
}
