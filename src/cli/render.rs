//! `fleet render`: draw a solution or a run trace as a map figure, a space-time figure
//! (SVG or PNG) and/or an HTML replay, and write a run trace as an MCAP file for Foxglove
//! (`--mcap`, see docs/MCAP.md).
//!
//! The input's kind is told from its content, not its name: a solution is JSON (its first
//! non-blank byte is `{`), anything else is read as a bincode trace.

use std::path::{Path, PathBuf};

use clap::Args;

use crate::map::{self, Cell, Grid};
use crate::render::{self, RenderError, Scene};
use crate::solution_file::SolutionFile;
use crate::trace::Trace;

use super::{write_output, CliError, EXIT_OK};

/// Traces are read with a ceiling on what a length prefix may claim, so a corrupt file is an
/// error instead of an attempt to allocate terabytes.
const TRACE_LIMIT_BYTES: usize = 2 << 30;

/// `fleet render`'s arguments.
#[derive(Debug, Clone, Args)]
pub struct RenderArgs {
    /// A solution from `fleet plan` (JSON) or a run trace from `fleet up --trace` (bincode).
    pub input: PathBuf,
    /// Write the figure here: FIGURE.svg or FIGURE.png (`-` for SVG on standard output).
    #[arg(long, value_name = "FIGURE")]
    pub out: Option<PathBuf>,
    /// The MovingAI .map for a solution that carries no map rows.
    #[arg(long, value_name = "M")]
    pub map: Option<PathBuf>,
    /// Draw the space-time figure (x, y and time rising) instead of the map figure.
    #[arg(long)]
    pub space_time: bool,
    /// Also write the self-contained HTML replay here.
    #[arg(long, value_name = "FILE")]
    pub html: Option<PathBuf>,
    /// Also write the run as an MCAP file here, with Foxglove's schemas (a trace only: a
    /// solution has no run to show).
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FigureFormat {
    Svg,
    Png,
}

fn figure_format(out: &Path) -> Result<FigureFormat, CliError> {
    if out.as_os_str() == "-" {
        return Ok(FigureFormat::Svg);
    }
    let ext = out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("svg") => Ok(FigureFormat::Svg),
        Some("png") => Ok(FigureFormat::Png),
        _ => Err(CliError::Usage(format!(
            "--out must name a .svg or .png file, found {}",
            out.display()
        ))),
    }
}

/// Writes every output asked for and returns [`EXIT_OK`]; all output paths are checked
/// before the input is read. Bad input (a broken solution or trace, `--mcap` for a
/// solution) is a [`CliError`] with exit code 2.
pub fn run(args: &RenderArgs) -> Result<u8, CliError> {
    if args.out.is_none() && args.html.is_none() && args.mcap.is_none() {
        return Err(CliError::Usage(
            "nothing to write: give --out FIGURE.svg|.png, --html FILE and/or --mcap FILE"
                .to_string(),
        ));
    }
    let format = args.out.as_deref().map(figure_format).transpose()?;
    if args.mcap.as_deref().is_some_and(|p| p.as_os_str() == "-") {
        return Err(CliError::Usage(
            "--mcap needs a file (an MCAP file is written with seeks, not to a pipe)".to_string(),
        ));
    }
    for path in [&args.out, &args.html, &args.mcap].into_iter().flatten() {
        crate::output::check_output_file(path)?;
    }
    let (scene, trace) = load_input(&args.input, args.map.as_deref())?;
    if let Some(mcap) = &args.mcap {
        let Some(trace) = &trace else {
            return Err(CliError::Usage(format!(
                "{}: --mcap needs a run trace (from fleet up --trace); this is a solution",
                args.input.display()
            )));
        };
        render::write_mcap(trace, mcap).map_err(|e| match e {
            RenderError::Write { path, source } => CliError::Write { path, source },
            other if other.is_bad_input() => render_error(&args.input, other),
            other => render_error(mcap, other),
        })?;
    }
    if let (Some(out), Some(format)) = (&args.out, format) {
        let svg = if args.space_time {
            render::render_space_time_svg(&scene)
        } else {
            render::render_map_svg(&scene)
        };
        match format {
            FigureFormat::Svg => write_output(out, &svg)?,
            FigureFormat::Png => {
                let png = render::svg_to_png(&svg).map_err(|e| output_error(out, e))?;
                std::fs::write(out, png).map_err(|source| CliError::Write {
                    path: out.clone(),
                    source,
                })?;
            }
        }
    }
    if let Some(html) = &args.html {
        write_output(html, &render::render_replay_html(&scene))?;
    }
    Ok(EXIT_OK)
}

fn render_error(path: &Path, source: RenderError) -> CliError {
    CliError::Render {
        path: path.to_path_buf(),
        source,
    }
}

fn output_error(out: &Path, e: RenderError) -> CliError {
    match e {
        RenderError::Write { path, source } => CliError::Write { path, source },
        other => render_error(out, other),
    }
}

/// Reads `input` as a solution or a trace and builds the scene to draw.
pub fn load_scene(input: &Path, map_path: Option<&Path>) -> Result<Scene, CliError> {
    load_input(input, map_path).map(|(scene, _)| scene)
}

/// [`load_scene`], and the trace itself when `input` is one.
fn load_input(input: &Path, map_path: Option<&Path>) -> Result<(Scene, Option<Trace>), CliError> {
    let bytes = std::fs::read(input).map_err(|source| CliError::Unreadable {
        path: input.to_path_buf(),
        source,
    })?;
    let looks_like_json = bytes
        .iter()
        .find(|b| !b.is_ascii_whitespace())
        .is_some_and(|&b| b == b'{');
    if looks_like_json {
        let file: SolutionFile =
            serde_json::from_slice(&bytes).map_err(|source| CliError::NotASolution {
                path: input.to_path_buf(),
                line: source.line(),
                source,
            })?;
        let grid = solution_grid(input, &file, map_path)?;
        let goals = solution_goals(input, &file, &grid);
        let scene = Scene::from_solution(&file, grid, goals.as_deref())
            .map_err(|e| render_error(input, e))?;
        Ok((scene, None))
    } else {
        if map_path.is_some() {
            tracing::info!("a trace carries its map; --map is not used");
        }
        let config = bincode::config::standard().with_limit::<TRACE_LIMIT_BYTES>();
        let (trace, read): (Trace, usize) = bincode::serde::decode_from_slice(&bytes, config)
            .map_err(|source| CliError::NeitherSolutionNorTrace {
                path: input.to_path_buf(),
                source,
            })?;
        if read != bytes.len() {
            return Err(CliError::TraceTrailingBytes {
                path: input.to_path_buf(),
                read,
                len: bytes.len(),
            });
        }
        let scene = Scene::from_trace(&trace).map_err(|e| render_error(input, e))?;
        Ok((scene, Some(trace)))
    }
}

/// A path named inside a file: as given, or relative to that file's folder.
fn resolve(named: &str, beside: &Path) -> PathBuf {
    let path = PathBuf::from(named);
    if path.is_absolute() || path.exists() {
        return path;
    }
    match beside.parent() {
        Some(dir) if dir.join(&path).exists() => dir.join(path),
        _ => path,
    }
}

/// The map a solution is drawn on: `--map`, the rows the solution carries, its scenario's
/// map, or the `.map` it names, in that order.
fn solution_grid(
    input: &Path,
    file: &SolutionFile,
    map_path: Option<&Path>,
) -> Result<Grid, CliError> {
    if let Some(path) = map_path {
        return Ok(map::read_map(path)?);
    }
    if let Some(rows) = &file.grid {
        return render::grid_from_rows(rows).map_err(|e| render_error(input, e));
    }
    if let Some(scenario) = &file.scenario {
        return Ok(map::read_scenario(&resolve(scenario, input))?.grid);
    }
    if file.map.ends_with(".map") {
        let path = resolve(&file.map, input);
        if path.exists() {
            return Ok(map::read_map(&path)?);
        }
    }
    Err(CliError::NoMap {
        path: input.to_path_buf(),
        map: file.map.clone(),
    })
}

/// Every robot's goal, when the solution's scenario or scen can still be read: it is what
/// shows where an unsolved robot wanted to go. Without it the figure still draws, so a
/// missing or changed file is only logged.
fn solution_goals(input: &Path, file: &SolutionFile, grid: &Grid) -> Option<Vec<Cell>> {
    let tasks = if let Some(scenario) = &file.scenario {
        map::read_scenario(&resolve(scenario, input))
            .map(|s| s.tasks())
            .map_err(|e| tracing::info!(error = %e, "goals not drawn from the scenario"))
            .ok()?
    } else if let Some(scen) = &file.scen {
        map::read_scen(&resolve(scen, input), grid, Some(file.agents))
            .map_err(|e| tracing::info!(error = %e, "goals not drawn from the scen"))
            .ok()?
    } else {
        return None;
    };
    let starts_agree = tasks.len() == file.paths.len()
        && tasks
            .iter()
            .zip(&file.paths)
            .all(|(t, p)| p.first() == Some(&[t.start.x, t.start.y]));
    if !starts_agree {
        tracing::info!("the scenario's starts differ from the solution's; goals not drawn from it");
        return None;
    }
    Some(tasks.iter().map(|t| t.goal).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figure_format_follows_the_extension() {
        assert_eq!(
            figure_format(Path::new("a/b.SVG")).unwrap(),
            FigureFormat::Svg
        );
        assert_eq!(
            figure_format(Path::new("b.png")).unwrap(),
            FigureFormat::Png
        );
        assert_eq!(figure_format(Path::new("-")).unwrap(), FigureFormat::Svg);
        assert!(matches!(
            figure_format(Path::new("b.jpg")),
            Err(CliError::Usage(_))
        ));
    }
}
