//! The one progress-bar look of `marlas` (training epochs, experiment trials, distributed runs,
//! the ticks of `marlas run`):
//!
//! ```text
//!        compare [=================>                      ] 120/280 trials  msg  [00:00:12, ~00:00:16 left]
//! ```
//!
//! Bars draw on stderr and are hidden when stderr is not a terminal (indicatif's own check), so
//! logs and pipes get no control characters.

use indicatif::{ProgressBar, ProgressStyle};

/// The bar's template: an optional right-aligned label, the bar, the count with its unit, the
/// caller's message, then elapsed time and time left.
fn template(labelled: bool, unit: &str) -> String {
    let head = if labelled { "{prefix:>14} " } else { "" };
    format!("{head}[{{bar:40}}] {{pos}}/{{len}} {unit}  {{msg}}  [{{elapsed_precise}}, ~{{eta}} left]")
}

fn style(labelled: bool, unit: &str) -> ProgressStyle {
    // The template is ours; a unit that breaks it still gets a plain bar rather than a panic.
    ProgressStyle::with_template(&template(labelled, unit))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

/// A bar of `len` steps counted in `unit` ("trials", "epochs"), labelled `label` ("" for none).
pub fn bar(len: u64, label: &str, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len).with_style(style(!label.is_empty(), unit));
    if !label.is_empty() {
        bar.set_prefix(label.to_string());
    }
    bar
}

/// A bar that draws nothing (`--quiet`), with the same methods as a visible one.
pub fn hidden() -> ProgressBar {
    ProgressBar::hidden()
}

#[cfg(test)]
mod tests {
    use std::io::IsTerminal;

    use super::*;

    #[test]
    fn every_unit_in_use_gives_a_valid_template() {
        for unit in ["epochs", "trials", "runs over Zenoh", "ticks"] {
            for labelled in [true, false] {
                let t = template(labelled, unit);
                assert!(ProgressStyle::with_template(&t).is_ok(), "{t}");
                assert!(t.contains(&format!("{{pos}}/{{len}} {unit}")), "{t}");
                assert_eq!(t.contains("{prefix"), labelled, "{t}");
            }
        }
        // A unit with template syntax in it still gives a working bar, never a panic.
        let odd = bar(4, "", "{oops");
        odd.inc(1);
        assert_eq!(odd.position(), 1);
    }

    #[test]
    fn bars_count_and_hide_off_a_terminal() {
        let b = bar(10, "compare", "trials");
        b.inc(3);
        assert_eq!((b.position(), b.length()), (3, Some(10)));
        assert_eq!(b.prefix(), "compare");
        assert_eq!(b.is_hidden(), !std::io::stderr().is_terminal());
        assert!(hidden().is_hidden());
        b.finish_and_clear();
    }
}
