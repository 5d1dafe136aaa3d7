#!/usr/bin/env bash
# Issue 39: the realistic generator's speed against the flat one it replaced (commit
# f95aa41, `crates/dataset/src/synth/`), same machine, same command, interleaved.
#
#   configs/experiments/synth-speed.sh            # 400 photos at 1280 x 1024, twice each
#   N=3330 ROUNDS=1 configs/experiments/synth-speed.sh
#
# The old generator is rebuilt from the repository's history as a small crate under $WORK
# (its modules as they were, a main that calls its `generate`), so that no old checkout
# of the whole workspace has to be built. Needs target/release/garm-data. Figures:
# BENCHMARKS.md, "Data pipeline".
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$(pwd)
B=${B:-target/release}
WORK=${WORK:-/tmp/synth-speed}
N=${N:-400}
ROUNDS=${ROUNDS:-2}
OLD=f95aa41
mkdir -p "$WORK/old/src/bin"
for f in $(git ls-tree --name-only "$OLD" crates/dataset/src/synth/); do
    git show "$OLD:$f" > "$WORK/old/src/$(basename "$f")"
done
mv "$WORK/old/src/mod.rs" "$WORK/old/src/lib.rs"
# The three things the old module took from garm-data, given here.
python3 - "$WORK/old/src" <<'PY'
import sys
src = sys.argv[1]
p = f"{src}/lib.rs"
s = open(p).read().replace("use crate::sample::LandmarkPoint;\n", """
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkPoint { pub landmark_id: usize, pub x_px: f32, pub y_px: f32, pub visibility: Option<u8> }
""").replace("crate::bundle::png_size_bound", "garm_io::space::png_size_bound")
open(p, "w").write(s)
p = f"{src}/wardrobe.rs"
s = open(p).read().replace("pub use crate::bundle::WARDROBE_FILE;",
                           'pub const WARDROBE_FILE: &str = "wardrobe.json";')
open(p, "w").write(s)
PY
cat > "$WORK/old/src/bin/gen.rs" <<'RS'
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let cfg = oldsynth::SynthConfig { count: a[2].parse().unwrap(), ..Default::default() };
    let s = oldsynth::generate(&cfg, std::path::Path::new(&a[1]), false).unwrap();
    println!("generated {} samples in {:.1} s", s.samples.len(), s.elapsed_secs);
}
RS
cat > "$WORK/old/Cargo.toml" <<TOML
[package]
name = "oldsynth"
version = "0.1.0"
edition = "2024"
[dependencies]
garm-taxonomy = { path = "$ROOT/crates/taxonomy" }
garm-io = { path = "$ROOT/crates/io" }
garm-layout = { path = "$ROOT/crates/layout" }
image = { version = "0.25.8", default-features = false, features = ["png", "jpeg", "rayon"] }
indicatif = { version = "0.18", features = ["rayon"] }
rand = { version = "0.9", default-features = false, features = ["std"] }
rand_chacha = "0.9"
rayon = "1.11"
serde = { version = "1.0", features = ["derive"] }
serde_json = "1.0"
thiserror = "2.0"
[workspace]
TOML
cp Cargo.lock "$WORK/old/"
(cd "$WORK/old" && cargo build --release --offline -q)
for _ in $(seq "$ROUNDS"); do
    rm -rf "$WORK/out-old" "$WORK/out-new"
    echo "old: $("$WORK/old/target/release/gen" "$WORK/out-old" "$N")"
    echo "new: $($B/garm-data synth --out "$WORK/out-new" --count "$N" --seed 0 2>&1 | grep generated)"
done
