//! The inline ASCII map of a scenario (`[map] rows = """..."""`): MovingAI's characters, and
//! `#` for a wall too, one row a line; blank lines and surrounding spaces are ignored.

use toml::Spanned;

use crate::map::{Grid, MapError};

/// The largest side of an inline map, as of a `.map` file's header.
const MAX_SIDE: usize = 1 << 14;

/// Parses the rows; `line_of` names the line of a byte offset of the scenario text.
pub(super) fn parse_rows(
    rows: &Spanned<String>,
    origin: &str,
    line_of: &dyn Fn(usize) -> usize,
) -> Result<Grid, MapError> {
    // TOML drops the newline right after an opening `"""`, so the first row is on the line
    // after the key.
    let text = rows.get_ref();
    let first_line = line_of(rows.span().start) + usize::from(!text.is_empty());
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (first_line + i, l.trim_end_matches('\r').trim()))
        .filter(|(_, l)| !l.is_empty())
        .collect();
    let Some(&(_, first)) = lines.first() else {
        return Err(MapError::NoRows {
            path: origin.to_string(),
            line: first_line,
        });
    };
    let width = first.chars().count();
    if width > MAX_SIDE || lines.len() > MAX_SIDE {
        return Err(MapError::InlineTooLarge {
            path: origin.to_string(),
            line: first_line,
            width,
            height: lines.len(),
        });
    }
    let mut free = Vec::with_capacity(width * lines.len());
    for &(line, row) in &lines {
        let found = row.chars().count();
        if found != width {
            return Err(MapError::RowLength {
                path: origin.to_string(),
                line,
                expected: width,
                found,
            });
        }
        for (column, ch) in row.chars().enumerate() {
            free.push(match ch {
                '.' | 'G' | 'S' => true,
                '@' | 'O' | 'T' | 'W' | '#' => false,
                _ => {
                    return Err(MapError::UnknownCharacter {
                        path: origin.to_string(),
                        line,
                        column: column + 1,
                        ch,
                    })
                }
            });
        }
    }
    Ok(Grid::from_free(width as u32, lines.len() as u32, free))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Cell;

    fn rows(text: &str) -> Result<Grid, MapError> {
        // As if the key were on line 3.
        parse_rows(&Spanned::new(0..1, text.to_string()), "s.toml", &|_| 3)
    }

    #[test]
    fn hash_and_at_are_walls_and_blank_lines_are_skipped() {
        let grid = rows("#.@\n\n  G.S  \n").unwrap();
        assert_eq!((grid.width(), grid.height()), (3, 2));
        assert!(!grid.is_free(Cell::new(0, 0)) && grid.is_free(Cell::new(1, 0)));
        assert!(!grid.is_free(Cell::new(2, 0)) && grid.is_free(Cell::new(2, 1)));
    }

    #[test]
    fn errors_name_the_line_of_the_row() {
        assert_eq!(
            rows("...\n..\n").unwrap_err().to_string(),
            "s.toml:5: the row has 2 cells, the header says width 3"
        );
        assert_eq!(
            rows("..\n.x\n").unwrap_err().to_string(),
            "s.toml:5:2: unknown map character 'x' (free: . G S, blocked: @ O T W)"
        );
        assert_eq!(
            rows("\n").unwrap_err().to_string(),
            "s.toml:4: the inline map has no rows"
        );
        let wide = ".".repeat(MAX_SIDE + 1);
        assert!(matches!(
            rows(&wide),
            Err(MapError::InlineTooLarge { width, .. }) if width == MAX_SIDE + 1
        ));
    }
}
