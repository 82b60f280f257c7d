//! MovingAI `.map` and `.scen` files (Stern et al. 2019), the formats of the standard MAPF
//! benchmark.
//!
//! `.`, `G` and `S` are passable; `@`, `O`, `T` and `W` are blocked; any other character is an
//! error rather than a silent wall, because a stray character usually means a damaged file.
//! CRLF line ends and a missing final newline are accepted.

use std::path::Path;

use super::{Cell, Grid, MapError, Task};

/// Characters MovingAI defines for terrain; see the module doc for which are passable.
fn terrain(ch: char) -> Option<bool> {
    match ch {
        '.' | 'G' | 'S' => Some(true),
        '@' | 'O' | 'T' | 'W' => Some(false),
        _ => None,
    }
}

/// Lines of a text file with CR stripped, numbered from 1.
fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
}

fn read_text(path: &Path) -> Result<String, MapError> {
    std::fs::read_to_string(path).map_err(|source| MapError::Unreadable {
        path: path.display().to_string(),
        source,
    })
}

/// Reads a MovingAI `.map` file.
pub fn read_map(path: &Path) -> Result<Grid, MapError> {
    parse_map(&read_text(path)?, &path.display().to_string())
}

/// Parses the text of a MovingAI `.map`; `origin` names the source in error messages.
pub fn parse_map(text: &str, origin: &str) -> Result<Grid, MapError> {
    let mut lines = numbered_lines(text);
    let mut header = |expected: &'static str| -> Result<(usize, String), MapError> {
        match lines.next() {
            Some((line, content)) => Ok((line, content.trim().to_string())),
            None => Err(MapError::MissingHeader {
                path: origin.to_string(),
                expected,
            }),
        }
    };
    let (line, kind) = header("type octile")?;
    if kind.split_whitespace().next() != Some("type") {
        return Err(MapError::BadHeader {
            path: origin.to_string(),
            line,
            expected: "type octile",
            found: kind,
        });
    }
    let height = header_number(header("height H")?, "height", origin)?;
    let width = header_number(header("width W")?, "width", origin)?;
    let (line, map_word) = header("map")?;
    if map_word != "map" {
        return Err(MapError::BadHeader {
            path: origin.to_string(),
            line,
            expected: "map",
            found: map_word,
        });
    }
    // Every cell is at least one byte of text, so a header that claims more cells than the
    // file has bytes must not reserve them: it fails below as soon as the rows run out.
    let cells = (width as usize) * (height as usize);
    let mut free = Vec::with_capacity(cells.min(text.len()));
    let mut rows = 0u32;
    for (line, row) in lines {
        if rows == height {
            if row.trim().is_empty() {
                continue;
            }
            return Err(MapError::TooManyRows {
                path: origin.to_string(),
                line,
                height,
            });
        }
        let found = row.chars().count();
        if found != width as usize {
            return Err(MapError::RowLength {
                path: origin.to_string(),
                line,
                expected: width as usize,
                found,
            });
        }
        for (column, ch) in row.chars().enumerate() {
            match terrain(ch) {
                Some(passable) => free.push(passable),
                None => {
                    return Err(MapError::UnknownCharacter {
                        path: origin.to_string(),
                        line,
                        column: column + 1,
                        ch,
                    })
                }
            }
        }
        rows += 1;
    }
    if rows < height {
        return Err(MapError::TooFewRows {
            path: origin.to_string(),
            expected: height,
            found: rows,
        });
    }
    Ok(Grid::from_free(width, height, free))
}

fn header_number(
    (line, content): (usize, String),
    key: &'static str,
    origin: &str,
) -> Result<u32, MapError> {
    let mut words = content.split_whitespace();
    let bad = || MapError::BadHeader {
        path: origin.to_string(),
        line,
        expected: if key == "height" {
            "height H"
        } else {
            "width W"
        },
        found: content.clone(),
    };
    if words.next() != Some(key) {
        return Err(bad());
    }
    let value: u32 = words.next().and_then(|w| w.parse().ok()).ok_or_else(bad)?;
    if words.next().is_some() {
        return Err(bad());
    }
    // One cell index must fit a u32 and a map wider than this is not a grid anyone plans on.
    if value == 0 || value > 1 << 14 {
        return Err(MapError::BadDimension {
            path: origin.to_string(),
            line,
            key,
            value,
        });
    }
    Ok(value)
}

/// Reads the first `agents` tasks of a MovingAI `.scen` file (all of them for `None`) and
/// checks them against `grid`.
pub fn read_scen(path: &Path, grid: &Grid, agents: Option<usize>) -> Result<Vec<Task>, MapError> {
    parse_scen(&read_text(path)?, &path.display().to_string(), grid, agents)
}

/// Parses a `.scen`: a `version` line, then one agent per line with nine tab-separated fields
/// `bucket map width height start_x start_y goal_x goal_y optimal_length`.
pub fn parse_scen(
    text: &str,
    origin: &str,
    grid: &Grid,
    agents: Option<usize>,
) -> Result<Vec<Task>, MapError> {
    let err_path = || origin.to_string();
    let mut lines = numbered_lines(text);
    match lines.next() {
        Some((_, l)) if l.trim_start().starts_with("version") => {}
        Some((line, l)) => {
            return Err(MapError::BadHeader {
                path: err_path(),
                line,
                expected: "version 1",
                found: l.trim().to_string(),
            })
        }
        None => {
            return Err(MapError::MissingHeader {
                path: err_path(),
                expected: "version 1",
            })
        }
    }
    // `agents` is whatever the user typed; a file cannot hold more agents than it has lines,
    // so reserve no more than that (a huge count must end in NotEnoughAgents, not an abort).
    let mut tasks = Vec::with_capacity(agents.unwrap_or(0).min(text.lines().count()));
    for (line, content) in lines {
        if Some(tasks.len()) == agents {
            break;
        }
        if content.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = if content.contains('\t') {
            content.split('\t').collect()
        } else {
            content.split_whitespace().collect()
        };
        if fields.len() != 9 {
            return Err(MapError::ScenFieldCount {
                path: err_path(),
                line,
                found: fields.len(),
            });
        }
        let number = |i: usize, name: &'static str| -> Result<u32, MapError> {
            fields[i]
                .trim()
                .parse::<u32>()
                .map_err(|_| MapError::ScenBadNumber {
                    path: err_path(),
                    line,
                    field: name,
                    found: fields[i].trim().to_string(),
                })
        };
        let (w, h) = (number(2, "width")?, number(3, "height")?);
        if (w, h) != (grid.width(), grid.height()) {
            return Err(MapError::ScenMapSize {
                path: err_path(),
                line,
                scen: (w, h),
                map: (grid.width(), grid.height()),
            });
        }
        let start = Cell::new(number(4, "start_x")?, number(5, "start_y")?);
        let goal = Cell::new(number(6, "goal_x")?, number(7, "goal_y")?);
        tasks.push(Task { start, goal });
        check_task(grid, &tasks, origin, (line, line))?;
    }
    match agents {
        Some(asked) if tasks.len() < asked => Err(MapError::NotEnoughAgents {
            path: err_path(),
            asked,
            found: tasks.len(),
        }),
        None if tasks.is_empty() => Err(MapError::NoAgents { path: err_path() }),
        _ => Ok(tasks),
    }
}

/// Checks the newest task of `tasks` against the grid and the tasks before it: start and goal
/// on the map and free, and neither shared with an earlier robot (two robots cannot stand on
/// one cell, and two cannot both stay on one goal forever). `lines` are where the start and
/// the goal are written.
pub(crate) fn check_task(
    grid: &Grid,
    tasks: &[Task],
    origin: &str,
    lines: (usize, usize),
) -> Result<(), MapError> {
    let Some((task, earlier)) = tasks.split_last() else {
        return Ok(());
    };
    for (what, cell, line) in [("start", task.start, lines.0), ("goal", task.goal, lines.1)] {
        if !grid.contains(cell) {
            return Err(MapError::OffMap {
                path: origin.to_string(),
                line,
                what,
                cell,
                width: grid.width(),
                height: grid.height(),
            });
        }
        if !grid.is_free(cell) {
            return Err(MapError::OnWall {
                path: origin.to_string(),
                line,
                what,
                cell,
            });
        }
    }
    if let Some(other) = earlier.iter().position(|t| t.start == task.start) {
        return Err(MapError::SharedCell {
            path: origin.to_string(),
            line: lines.0,
            what: "start",
            cell: task.start,
            robot: tasks.len(),
            other: other + 1,
        });
    }
    if let Some(other) = earlier.iter().position(|t| t.goal == task.goal) {
        return Err(MapError::SharedCell {
            path: origin.to_string(),
            line: lines.1,
            what: "goal",
            cell: task.goal,
            robot: tasks.len(),
            other: other + 1,
        });
    }
    Ok(())
}

/// A grid from ASCII rows, for tests.
#[cfg(test)]
pub(crate) fn test_grid(rows: &[&str]) -> Grid {
    let text = format!(
        "type octile\nheight {}\nwidth {}\nmap\n{}\n",
        rows.len(),
        rows[0].len(),
        rows.join("\n")
    );
    parse_map(&text, "test.map").expect("a valid test map")
}

/// The task from `start` (x, y) to `goal` (x, y), for tests.
#[cfg(test)]
pub(crate) fn test_task(start: (u32, u32), goal: (u32, u32)) -> super::Task {
    super::Task {
        start: super::Cell::new(start.0, start.1),
        goal: super::Cell::new(goal.0, goal.1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = "type octile\nheight 2\nwidth 3\nmap\n.@.\nG.T\n";

    #[test]
    fn parses_passable_and_blocked_characters() {
        let grid = parse_map(SMALL, "small.map").unwrap();
        assert_eq!((grid.width(), grid.height()), (3, 2));
        assert!(grid.is_free(Cell::new(0, 0)));
        assert!(!grid.is_free(Cell::new(1, 0)));
        assert!(grid.is_free(Cell::new(0, 1)));
        assert!(!grid.is_free(Cell::new(2, 1)));
    }

    #[test]
    fn accepts_crlf_and_missing_final_newline() {
        let crlf = SMALL.replace('\n', "\r\n");
        let trimmed = SMALL.trim_end();
        let a = parse_map(SMALL, "a").unwrap();
        assert_eq!(parse_map(&crlf, "b").unwrap(), a);
        assert_eq!(parse_map(trimmed, "c").unwrap(), a);
    }

    #[test]
    fn short_row_names_file_and_line() {
        let text = "type octile\nheight 2\nwidth 3\nmap\n.@.\nG.\n";
        let err = parse_map(text, "bad.map").unwrap_err().to_string();
        assert_eq!(
            err,
            "bad.map:6: the row has 2 cells, the header says width 3"
        );
    }

    #[test]
    fn unknown_character_is_an_error() {
        let text = "type octile\nheight 1\nwidth 3\nmap\n.x.\n";
        let err = parse_map(text, "bad.map").unwrap_err().to_string();
        assert!(err.starts_with("bad.map:5:2: "), "{err}");
    }

    #[test]
    fn scen_for_another_map_size_is_rejected() {
        let grid = parse_map(SMALL, "small.map").unwrap();
        let scen = "version 1\n0\tsmall.map\t4\t2\t0\t0\t2\t0\t2\n";
        let err = parse_scen(scen, "s.scen", &grid, Some(1))
            .unwrap_err()
            .to_string();
        assert!(err.contains("s.scen:2:"), "{err}");
        assert!(err.contains("4x2"), "{err}");
    }

    #[test]
    fn huge_header_without_rows_is_too_few_rows() {
        let text = "type octile\nheight 16384\nwidth 16384\nmap\n....\n";
        let err = parse_map(text, "big.map").unwrap_err().to_string();
        assert_eq!(
            err,
            "big.map:5: the row has 4 cells, the header says width 16384"
        );
        let text = "type octile\nheight 16384\nwidth 16384\nmap\n";
        let err = parse_map(text, "big.map").unwrap_err().to_string();
        assert_eq!(
            err,
            "big.map: the header says height 16384 but the map has only 0 rows"
        );
    }

    #[test]
    fn an_agent_count_no_file_could_hold_is_an_error() {
        let grid = parse_map(SMALL, "small.map").unwrap();
        let scen = "version 1\n0\tsmall.map\t3\t2\t0\t0\t2\t0\t2\n";
        let err = parse_scen(scen, "s.scen", &grid, Some(usize::MAX))
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            format!(
                "s.scen: {} agents asked for, but the file holds only 1",
                usize::MAX
            )
        );
    }

    #[test]
    fn too_many_agents_asked() {
        let grid = parse_map(SMALL, "small.map").unwrap();
        let scen = "version 1\n0\tsmall.map\t3\t2\t0\t0\t2\t0\t2\n";
        let tasks = parse_scen(scen, "s.scen", &grid, Some(1)).unwrap();
        assert_eq!(tasks[0].goal, Cell::new(2, 0));
        let err = parse_scen(scen, "s.scen", &grid, Some(2))
            .unwrap_err()
            .to_string();
        assert_eq!(err, "s.scen: 2 agents asked for, but the file holds only 1");
    }
}
