//! The field's cells as the hot path reads them: walled in, so that moves, feasibility and
//! sonar rays need no test for the field's edges.

use crate::geometry::{Heading, Position};

/// What a square of the [`Grid`] holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Square {
    Free,
    Mine,
    /// The border around the field.
    Wall,
}

/// The field's squares inside a border of walls one square wide, so that a step or a sonar
/// ray needs no test for the edges: leaving the field means meeting a wall. Cell `(x, y)` is
/// square `(y + 1) · (width + 2) + x + 1`.
#[derive(Debug, Clone)]
pub(crate) struct Grid {
    squares: Vec<Square>,
    /// Squares per row: the field's width and the two walls.
    stride: usize,
    /// The change of square index one step in each heading, by [`Heading::index`].
    offsets: [isize; 8],
}

impl Grid {
    /// A field of free cells, walled in.
    pub(crate) fn new(width: usize, height: usize) -> Self {
        let stride = width + 2;
        let mut squares = vec![Square::Wall; stride * (height + 2)];
        for y in 0..height {
            let row = (y + 1) * stride;
            squares[row + 1..row + 1 + width].fill(Square::Free);
        }
        // Sides are at most MAX_SIDE (checked), far below isize::MAX.
        let row = isize::try_from(stride).unwrap_or(isize::MAX);
        let offsets = Heading::ALL.map(|h| {
            let (dx, dy) = h.delta();
            dy * row + dx
        });
        Self {
            squares,
            stride,
            offsets,
        }
    }

    /// The square of cell `p` (inside the field).
    #[inline]
    pub(crate) fn index(&self, p: Position) -> usize {
        (p.y + 1) * self.stride + p.x + 1
    }

    /// The square one step from square `at` in `heading`. From a cell of the field it is a
    /// cell or a wall, never outside the grid.
    #[inline]
    pub(crate) fn towards(&self, at: usize, heading: Heading) -> usize {
        at.wrapping_add_signed(self.offsets[heading.index()])
    }

    #[inline]
    pub(crate) fn get(&self, at: usize) -> Square {
        self.squares[at]
    }

    /// Put a mine on cell `p`, or take it away.
    pub(crate) fn set_mine(&mut self, p: Position, mine: bool) {
        let at = self.index(p);
        self.squares[at] = if mine { Square::Mine } else { Square::Free };
    }

    /// The squares from square `at` (a cell) to the nearest mine or wall in `heading`, that
    /// one included (at least 1).
    #[inline]
    pub(crate) fn obstacle_distance(&self, mut at: usize, heading: Heading) -> u32 {
        let mut d = 1;
        // The wall around the field ends every ray.
        loop {
            at = self.towards(at, heading);
            if self.get(at) != Square::Free {
                return d;
            }
            d += 1;
        }
    }
}
