//! Golden traces of the per-wheel pipeline: every field of every
//! `WheelOutput` over the benchmarks' trace, sample by sample, and over
//! every built-in scenario in closed loop (seed 1), second by second, must
//! stay what `tests/data/golden-outputs.txt.zst` recorded. A change made for
//! speed keeps the outputs: floats within 1e-5 relative (1e-6 absolute near
//! zero), states, events and every other non-number exactly.
//!
//! The fields are read from the output's `Debug` text, so a field added to
//! `WheelOutput` is compared without this file knowing it: the text's
//! numbers are the floats, the rest (field names, states, event kinds,
//! `Some`/`None`) its skeleton. A scenario second holds each number's sum
//! and sum of magnitudes over its samples, and a hash of the skeletons.
//!
//! `DATCOS_BLESS=1 cargo test -p datcos-sim --test integration golden`
//! records them again, after a change that is meant to alter the outputs.

use std::fmt::Write as _;
use std::io::{Read as _, Write as _};
use std::path::PathBuf;

use datcos_core::config::WheelConfig;
use datcos_core::pipeline::{WheelOutput, WheelPipeline};
use datcos_core::thresholds::Thresholds;
use datcos_sim::closed_loop::ClosedLoop;
use datcos_sim::scenario::{builtin, builtin_names};

#[path = "../../../core/benches/common/trace.rs"]
#[allow(dead_code)]
mod trace;

/// Floats agree within this share of their magnitude...
const RELATIVE: f64 = 1e-5;
/// ...or this much, near zero.
const ABSOLUTE: f64 = 1e-6;

/// One output as its skeleton and its numbers.
fn split(output: &WheelOutput) -> (String, Vec<f64>) {
    split_debug(output)
}

/// FNV-1a, stable across toolchains (the standard hasher is not promised to be).
#[derive(Clone, Copy)]
struct Fnv(u64);

impl Default for Fnv {
    fn default() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    fn add(&mut self, text: &str) {
        for byte in text.bytes() {
            self.0 = (self.0 ^ u64::from(byte)).wrapping_mul(0x0100_0000_01b3);
        }
    }
}

fn hash(text: &str) -> u64 {
    let mut h = Fnv::default();
    h.add(text);
    h.0
}

/// The golden text of the benchmark trace: a line per sample.
fn bench_lines(out: &mut String) {
    let mut pipeline = WheelPipeline::new(&WheelConfig::default(), &Thresholds::default())
        .unwrap_or_else(|e| panic!("{e}"));
    for (k, sample) in trace::samples().iter().enumerate() {
        let (skeleton, numbers) = split(&pipeline.step(sample, 1e-3));
        let numbers: Vec<String> = numbers.iter().map(|n| format!("{n:e}")).collect();
        let _ = writeln!(
            out,
            "bench {k}\t{:016x}\t{}",
            hash(&skeleton),
            numbers.join(" ")
        );
    }
}

/// One scenario second of one wheel: its skeletons' hash and each
/// number's sum and sum of magnitudes.
#[derive(Default)]
struct Second {
    skeletons: Fnv,
    sums: Vec<(f64, f64)>,
}

impl Second {
    fn add(&mut self, output: &WheelOutput) {
        let (skeleton, numbers) = split(output);
        self.skeletons.add(&skeleton);
        if self.sums.len() < numbers.len() {
            self.sums.resize(numbers.len(), (0.0, 0.0));
        }
        for (sum, n) in self.sums.iter_mut().zip(numbers) {
            sum.0 += n;
            sum.1 += n.abs();
        }
    }

    fn line(&self, out: &mut String, label: &str) {
        let sums: Vec<String> = self
            .sums
            .iter()
            .map(|(s, m)| format!("{s:e}/{m:e}"))
            .collect();
        let _ = writeln!(
            out,
            "{label}\t{:016x}\t{}",
            self.skeletons.0,
            sums.join(" ")
        );
    }
}

/// The golden text of every built-in scenario in closed loop, seed 1.
fn scenario_lines(out: &mut String) {
    for name in builtin_names() {
        let scenario = builtin(name).unwrap_or_else(|e| panic!("{e}"));
        let thresholds = scenario.thresholds().unwrap_or_else(|e| panic!("{e}"));
        let mut closed =
            ClosedLoop::new(&scenario, &thresholds, 1).unwrap_or_else(|e| panic!("{e}"));
        let mut seconds = [Second::default(), Second::default()];
        let mut second = 0;
        while !closed.is_finished() {
            let step = closed.step();
            let now = step.tick.t_ms / 1000;
            if now != second {
                for (wheel, s) in seconds.iter().enumerate() {
                    s.line(out, &format!("{name} {second} {wheel}"));
                }
                seconds = [Second::default(), Second::default()];
                second = now;
            }
            for (s, output) in seconds.iter_mut().zip(&step.outputs) {
                s.add(output);
            }
        }
        for (wheel, s) in seconds.iter().enumerate() {
            s.line(out, &format!("{name} {second} {wheel}"));
        }
    }
}

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/golden-outputs.txt.zst")
}

/// Whether a line agrees with its recording: label and skeleton hash
/// exactly, the numbers within the tolerance.
fn agree(got: &str, want: &str) -> Result<(), String> {
    let mut got_parts = got.split('\t');
    let mut want_parts = want.split('\t');
    let label = want_parts.next().unwrap_or_default();
    if got_parts.next() != Some(label) {
        return Err(format!("{label}: the line is {got}"));
    }
    if got_parts.next() != want_parts.next() {
        return Err(format!(
            "{label}: the skeleton (states, events, options) changed"
        ));
    }
    let number = |text: &str| {
        text.parse::<f64>()
            .map_err(|_| format!("{label}: '{text}' is not a number"))
    };
    let close = |a: f64, b: f64| (a - b).abs() <= RELATIVE * a.abs().max(b.abs()) + ABSOLUTE;
    let got_numbers: Vec<&str> = got_parts.next().unwrap_or_default().split(' ').collect();
    let want_numbers: Vec<&str> = want_parts.next().unwrap_or_default().split(' ').collect();
    if got_numbers.len() != want_numbers.len() {
        return Err(format!(
            "{label}: {} numbers, {} recorded",
            got_numbers.len(),
            want_numbers.len()
        ));
    }
    for (i, (g, w)) in got_numbers.iter().zip(&want_numbers).enumerate() {
        let ok = match (g.split_once('/'), w.split_once('/')) {
            // A sum is held to its terms' magnitude: it may cancel to zero.
            (Some((gs, gm)), Some((ws, wm))) => {
                let (gs, gm, ws, wm) = (number(gs)?, number(gm)?, number(ws)?, number(wm)?);
                close(gm, wm) && (gs - ws).abs() <= RELATIVE * gm.max(wm) + ABSOLUTE
            }
            (None, None) => close(number(g)?, number(w)?),
            _ => false,
        };
        if !ok {
            return Err(format!("{label}: number {i} is {g}, recorded {w}"));
        }
    }
    Ok(())
}

#[test]
fn the_pipeline_outputs_are_the_recorded_ones() {
    let mut text = String::new();
    bench_lines(&mut text);
    scenario_lines(&mut text);
    if std::env::var_os("DATCOS_BLESS").is_some() {
        let packed = zstd::encode_all(text.as_bytes(), 19).unwrap_or_else(|e| panic!("{e}"));
        let mut file = std::fs::File::create(golden_path()).unwrap_or_else(|e| panic!("{e}"));
        file.write_all(&packed).unwrap_or_else(|e| panic!("{e}"));
    }
    let mut recorded = String::new();
    let file = std::fs::File::open(golden_path()).unwrap_or_else(|e| panic!("{e}"));
    zstd::Decoder::new(file)
        .and_then(|mut d| d.read_to_string(&mut recorded))
        .unwrap_or_else(|e| panic!("{e}"));
    let got: Vec<&str> = text.lines().collect();
    let want: Vec<&str> = recorded.lines().collect();
    let mut failures = Vec::new();
    for (g, w) in got.iter().zip(&want) {
        if let Err(e) = agree(g, w) {
            failures.push(e);
        }
    }
    assert_eq!(
        got.len(),
        want.len(),
        "lines: {} now, {} recorded",
        got.len(),
        want.len()
    );
    assert!(
        failures.is_empty(),
        "{} lines differ, the first: {}",
        failures.len(),
        failures
            .iter()
            .take(5)
            .cloned()
            .collect::<Vec<_>>()
            .join("; ")
    );
}

#[test]
fn a_changed_output_is_caught() {
    let recorded = "bench 3\t00000000000000aa\t1.5e0 -2e-3";
    assert!(agree("bench 3\t00000000000000aa\t1.500001e0 -2e-3", recorded).is_ok());
    assert!(agree("bench 3\t00000000000000aa\t1.5001e0 -2e-3", recorded).is_err());
    assert!(agree("bench 3\t00000000000000ab\t1.5e0 -2e-3", recorded).is_err());
    assert!(agree("bench 3\t00000000000000aa\t1.5e0", recorded).is_err());
    // A sum that cancels is held to the magnitude of its terms.
    assert!(agree("x\tab\t1e-9/2e1", "x\tab\t-1e-9/2e1").is_ok());
    assert!(agree("x\tab\t1e-2/2e1", "x\tab\t-1e-2/2e1").is_err());
    let (skeleton, numbers) =
        split_text("Foo { a: 1.5, s: Slipping, b: Some(-2e-3), c: None, d: inf }");
    assert_eq!(
        skeleton,
        "Foo { a: #, s: Slipping, b: Some(#), c: None, d: inf }"
    );
    assert_eq!(numbers, vec![1.5, -2e-3]);
}

/// [`split`] of a text, for the test of the splitter itself.
fn split_text(text: &str) -> (String, Vec<f64>) {
    struct Shown<'a>(&'a str);
    impl std::fmt::Debug for Shown<'_> {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str(self.0)
        }
    }
    split_debug(&Shown(text))
}

fn split_debug(value: &impl std::fmt::Debug) -> (String, Vec<f64>) {
    let text = format!("{value:?}");
    let mut skeleton = String::new();
    let mut numbers = Vec::new();
    let mut token = String::new();
    for c in text.chars().chain(std::iter::once(' ')) {
        if c.is_alphanumeric() || matches!(c, '.' | '-' | '_' | '+') {
            token.push(c);
            continue;
        }
        if !token.is_empty() {
            match token.parse::<f64>() {
                Ok(n) if !token.chars().all(char::is_alphabetic) => {
                    numbers.push(n);
                    skeleton.push('#');
                }
                _ => skeleton.push_str(&token),
            }
            token.clear();
        }
        skeleton.push(c);
    }
    skeleton.pop();
    (skeleton, numbers)
}
