//! Hand-made fields and the text rendering.
//!
//! A field is drawn one row per line, top row (y = 0) first, one glyph per cell; whitespace
//! between glyphs is ignored and blank lines are skipped:
//!
//! | glyph | cell |
//! |---|---|
//! | `.` | free |
//! | `*` | mine |
//! | `T` | target |
//! | `↑ ↗ → ↘ ↓ ↙ ← ↖` | the vehicle, with its heading |
//! | `A` | the vehicle, facing the compass direction nearest to the target (parsing only) |
//! | `X` | the vehicle on a mine (rendering only: the end of a failed trial) |
//! | `@` | the vehicle on the target (rendering only: the end of a successful trial) |
//!
//! ```
//! use minefield::{Heading, Layout, Position};
//!
//! let layout = Layout::parse(
//!     "
//!     . . . T
//!     . * . .
//!     → . . .
//!     ",
//! )?;
//! assert_eq!((layout.width, layout.height), (4, 3));
//! assert_eq!(layout.vehicle, Position::new(0, 2));
//! assert_eq!(layout.heading, Some(Heading::East));
//! assert_eq!(layout.mines, vec![Position::new(1, 1)]);
//! assert_eq!(layout.to_string(), ". . . T\n. * . .\n→ . . .");
//! # Ok::<(), minefield::LayoutError>(())
//! ```

use std::collections::HashSet;
use std::fmt;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::config::ConfigError;
use crate::geometry::{Heading, Position};

/// A field described cell by cell: the input of [`Minefield::from_layout`](crate::Minefield::from_layout)
/// and the snapshot returned by [`Minefield::layout`](crate::Minefield::layout).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Layout {
    /// Number of columns.
    pub width: usize,
    /// Number of rows.
    pub height: usize,
    /// The vehicle's cell.
    pub vehicle: Position,
    /// The vehicle's heading; `None` means the compass direction nearest to the target.
    pub heading: Option<Heading>,
    /// The target's cell.
    pub target: Position,
    /// The mines' cells.
    pub mines: Vec<Position>,
}

/// Why a layout cannot be built.
#[derive(Debug, Error, Clone, PartialEq, Eq)]
pub enum LayoutError {
    /// The size or the mine count is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An object lies outside the field.
    #[error("{what} at {position} is outside the {width} × {height} field")]
    OutOfBounds {
        /// What it is (`"the vehicle"`, `"the target"`, `"a mine"`).
        what: &'static str,
        /// Where it is.
        position: Position,
        /// The field's width.
        width: usize,
        /// The field's height.
        height: usize,
    },
    /// Two objects share a cell.
    #[error("{first} and {second} are both at {position}")]
    Overlap {
        /// The shared cell.
        position: Position,
        /// One object.
        first: &'static str,
        /// The other.
        second: &'static str,
    },
    /// A character that is not a glyph.
    #[error(
        "line {line}, column {column}: unknown glyph `{glyph}` \
         (expected `.`, `*`, `T`, `A` or one of ↑ ↗ → ↘ ↓ ↙ ← ↖)"
    )]
    UnknownGlyph {
        /// Line in the text, from 1.
        line: usize,
        /// Column in the line (in characters), from 1.
        column: usize,
        /// The character.
        glyph: char,
    },
    /// Rows of different lengths.
    #[error("line {line}: the row has {got} cells, but the first row has {expected}")]
    RaggedRow {
        /// Line in the text, from 1.
        line: usize,
        /// Cells in this row.
        got: usize,
        /// Cells in the first row.
        expected: usize,
    },
    /// A second vehicle or target.
    #[error("line {line}, column {column}: a second {what}")]
    Duplicate {
        /// `"vehicle"` or `"target"`.
        what: &'static str,
        /// Line in the text, from 1.
        line: usize,
        /// Column in the line (in characters), from 1.
        column: usize,
    },
    /// No vehicle glyph.
    #[error("the layout has no vehicle (`A` or an arrow)")]
    NoVehicle,
    /// No target glyph.
    #[error("the layout has no target (`T`)")]
    NoTarget,
}

impl Layout {
    /// Parse a drawn field (glyphs in the [module documentation](self)). The size is the
    /// drawing's; it is validated by [`Minefield::from_layout`](crate::Minefield::from_layout),
    /// not here.
    pub fn parse(text: &str) -> Result<Layout, LayoutError> {
        let mut drawing = Drawing::default();
        for (line_index, line) in text.lines().enumerate() {
            drawing.read_line(line_index + 1, line)?;
        }
        drawing.finish()
    }

    /// Check that every object is inside the field and that no two share a cell (the size
    /// itself is checked by [`MinefieldConfig::check`](crate::MinefieldConfig::check)).
    pub fn check(&self) -> Result<(), LayoutError> {
        let inside = |what: &'static str, position: Position| {
            if position.x < self.width && position.y < self.height {
                Ok(())
            } else {
                Err(LayoutError::OutOfBounds {
                    what,
                    position,
                    width: self.width,
                    height: self.height,
                })
            }
        };
        inside("the vehicle", self.vehicle)?;
        inside("the target", self.target)?;
        if self.vehicle == self.target {
            return Err(LayoutError::Overlap {
                position: self.vehicle,
                first: "the vehicle",
                second: "the target",
            });
        }
        let mut seen = HashSet::with_capacity(self.mines.len());
        for &mine in &self.mines {
            inside("a mine", mine)?;
            let other = if mine == self.vehicle {
                Some("the vehicle")
            } else if mine == self.target {
                Some("the target")
            } else if !seen.insert(mine) {
                Some("another mine")
            } else {
                None
            };
            if let Some(second) = other {
                return Err(LayoutError::Overlap {
                    position: mine,
                    first: "a mine",
                    second,
                });
            }
        }
        Ok(())
    }
}

/// A drawn field read so far by [`Layout::parse`], one line at a time.
#[derive(Default)]
struct Drawing {
    /// Cells in the first row; `None` before it.
    width: Option<usize>,
    /// Rows read (blank lines skipped): also the `y` of the next row.
    height: usize,
    vehicle: Option<Position>,
    heading: Option<Heading>,
    target: Option<Position>,
    mines: Vec<Position>,
}

impl Drawing {
    /// Read line `line` (from 1) of the drawing: a row of glyphs, or nothing when it holds
    /// only whitespace.
    fn read_line(&mut self, line: usize, text: &str) -> Result<(), LayoutError> {
        let mut x = 0;
        for (column_index, glyph) in text.chars().enumerate() {
            if glyph.is_whitespace() {
                continue;
            }
            let here = Position::new(x, self.height);
            self.read_glyph(glyph, here, line, column_index + 1)?;
            x += 1;
        }
        if x == 0 {
            return Ok(()); // a blank line
        }
        self.end_row(line, x)
    }

    /// One glyph at cell `here`, drawn at `line` and `column` (from 1, in characters).
    fn read_glyph(
        &mut self,
        glyph: char,
        here: Position,
        line: usize,
        column: usize,
    ) -> Result<(), LayoutError> {
        match glyph {
            '.' => Ok(()),
            '*' => {
                self.mines.push(here);
                Ok(())
            }
            'T' => match self.target.replace(here) {
                Some(_) => Err(LayoutError::Duplicate {
                    what: "target",
                    line,
                    column,
                }),
                None => Ok(()),
            },
            'A' => self.place_vehicle(here, None, line, column),
            _ => match Heading::from_arrow(glyph) {
                Some(heading) => self.place_vehicle(here, Some(heading), line, column),
                None => Err(LayoutError::UnknownGlyph {
                    line,
                    column,
                    glyph,
                }),
            },
        }
    }

    /// The vehicle at `here`, unless the drawing already has one.
    fn place_vehicle(
        &mut self,
        here: Position,
        heading: Option<Heading>,
        line: usize,
        column: usize,
    ) -> Result<(), LayoutError> {
        if self.vehicle.replace(here).is_some() {
            return Err(LayoutError::Duplicate {
                what: "vehicle",
                line,
                column,
            });
        }
        self.heading = heading;
        Ok(())
    }

    /// Close a row of `cells` cells: every row has the first row's width.
    fn end_row(&mut self, line: usize, cells: usize) -> Result<(), LayoutError> {
        match self.width {
            None => self.width = Some(cells),
            Some(expected) if expected != cells => {
                return Err(LayoutError::RaggedRow {
                    line,
                    got: cells,
                    expected,
                });
            }
            Some(_) => {}
        }
        self.height += 1;
        Ok(())
    }

    /// The layout, once every line is read: it needs a vehicle and a target.
    fn finish(self) -> Result<Layout, LayoutError> {
        let vehicle = self.vehicle.ok_or(LayoutError::NoVehicle)?;
        let target = self.target.ok_or(LayoutError::NoTarget)?;
        Ok(Layout {
            width: self.width.unwrap_or(0),
            height: self.height,
            vehicle,
            heading: self.heading,
            target,
            mines: self.mines,
        })
    }
}

impl fmt::Display for Layout {
    /// The drawing [`Layout::parse`] reads back (`A` for a vehicle without a heading).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mines: HashSet<Position> = self.mines.iter().copied().collect();
        write_grid(
            f,
            self.width,
            self.height,
            |p| mines.contains(&p),
            self.target,
            self.vehicle,
            self.heading,
        )
    }
}

/// Write the grid: rows top to bottom, glyphs separated by spaces, no final newline.
pub(crate) fn write_grid(
    f: &mut fmt::Formatter<'_>,
    width: usize,
    height: usize,
    is_mine: impl Fn(Position) -> bool,
    target: Position,
    vehicle: Position,
    heading: Option<Heading>,
) -> fmt::Result {
    for y in 0..height {
        if y > 0 {
            f.write_str("\n")?;
        }
        for x in 0..width {
            if x > 0 {
                f.write_str(" ")?;
            }
            let p = Position::new(x, y);
            let glyph = if p == vehicle {
                if p == target {
                    '@'
                } else if is_mine(p) {
                    'X'
                } else {
                    heading.map_or('A', Heading::arrow)
                }
            } else if p == target {
                'T'
            } else if is_mine(p) {
                '*'
            } else {
                '.'
            };
            write!(f, "{glyph}")?;
        }
    }
    Ok(())
}
