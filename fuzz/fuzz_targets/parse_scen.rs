//! Arbitrary bytes as a MovingAI `.scen`, checked against two fixed grids (the 4x3 map of the
//! bad-input corpus and a 32x32 one, the size of the benchmark seeds) with several agent
//! counts, including ones a user could type but no file could hold.
#![no_main]

use std::sync::OnceLock;

use fleet::map::{parse_map, parse_scen, Grid};
use libfuzzer_sys::fuzz_target;

fn grids() -> &'static [Grid; 2] {
    static GRIDS: OnceLock<[Grid; 2]> = OnceLock::new();
    GRIDS.get_or_init(|| {
        let small = parse_map(include_str!("../../tests/bad-inputs/good.map"), "good.map")
            .expect("good.map parses");
        // 32x32 with a wall on every cell whose coordinates are both ≡ 3 (mod 4).
        let rows: Vec<String> = (0..32)
            .map(|y| {
                (0..32)
                    .map(|x| if x % 4 == 3 && y % 4 == 3 { '@' } else { '.' })
                    .collect()
            })
            .collect();
        let text = format!(
            "type octile\nheight 32\nwidth 32\nmap\n{}\n",
            rows.join("\n")
        );
        let large = parse_map(&text, "fuzz32.map").expect("the 32x32 map parses");
        [small, large]
    })
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    for grid in grids() {
        for agents in [None, Some(1), Some(3), Some(1 << 20), Some(usize::MAX)] {
            let Ok(tasks) = parse_scen(&text, "fuzz.scen", grid, agents) else {
                continue;
            };
            match agents {
                Some(asked) => assert_eq!(tasks.len(), asked),
                None => assert!(!tasks.is_empty()),
            }
            for (i, t) in tasks.iter().enumerate() {
                assert!(grid.is_free(t.start) && grid.is_free(t.goal));
                for earlier in &tasks[..i] {
                    assert_ne!(earlier.start, t.start);
                    assert_ne!(earlier.goal, t.goal);
                }
            }
        }
    }
});
