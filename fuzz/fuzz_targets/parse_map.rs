//! Arbitrary bytes as a MovingAI `.map`: the parser must answer Ok or Err, never panic, and
//! a grid it accepts must be the size its header says.
#![no_main]

use fleet::map::{parse_map, Cell};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The CLI reads files as UTF-8; lossy decoding lets every input reach the parser.
    let text = String::from_utf8_lossy(data);
    let Ok(grid) = parse_map(&text, "fuzz.map") else {
        return;
    };
    let (width, height) = (grid.width(), grid.height());
    assert!((1..=1 << 14).contains(&width) && (1..=1 << 14).contains(&height));
    assert_eq!(grid.len(), width as usize * height as usize);
    let rows = grid.to_rows();
    assert_eq!(rows.len(), height as usize);
    let free_in_rows: usize = rows
        .iter()
        .map(|r| {
            assert_eq!(r.chars().count(), width as usize);
            r.chars().filter(|&c| c == '.').count()
        })
        .sum();
    assert_eq!(free_in_rows, grid.free_cell_count());
    for index in 0..grid.len() as u32 {
        let cell = grid.cell(index);
        assert!(grid.contains(cell));
        assert_eq!(grid.index(cell), index);
        for n in grid.neighbours(index) {
            assert!(grid.is_free_index(n));
            assert_eq!(grid.cell(n).manhattan(cell), 1);
        }
    }
    assert!(!grid.contains(Cell::new(width, 0)) && !grid.contains(Cell::new(0, height)));
});
