//! The field's cells as the hot path reads them: walled in, so that moves and feasibility
//! need no test for the field's edges, and (up to 62 cells a side) the mines along every line
//! as bits, so that a sonar ray is a shift and a bit count.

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
    /// The mines along every line, for fields that fit ([`Lines::MAX_SIDE`]); larger fields
    /// walk their rays.
    lines: Option<Lines>,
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
            lines: Lines::new(width, height),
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
    #[inline]
    pub(crate) fn set_mine(&mut self, p: Position, mine: bool) {
        let at = self.index(p);
        self.squares[at] = if mine { Square::Mine } else { Square::Free };
        if let Some(lines) = &mut self.lines {
            lines.set_mine(p, mine);
        }
    }

    /// Take away the field's mines, all listed in `mines`.
    pub(crate) fn clear_mines(&mut self, mines: &[Position]) {
        for &p in mines {
            let at = self.index(p);
            self.squares[at] = Square::Free;
        }
        if let Some(lines) = &mut self.lines {
            // One copy of the walls, cheaper than four words a mine.
            lines.words.copy_from_slice(&lines.walls);
        }
    }

    /// The squares from cell `p` to the nearest mine or wall in each of `headings`, that one
    /// included (at least 1).
    #[inline]
    pub(crate) fn obstacle_distances<const N: usize>(
        &self,
        p: Position,
        headings: [Heading; N],
    ) -> [u32; N] {
        match &self.lines {
            Some(lines) => {
                let all = lines.obstacle_distances(p);
                headings.map(|h| all[h.index()])
            }
            None => {
                let at = self.index(p);
                headings.map(|h| self.walk(at, h))
            }
        }
    }

    /// [`Grid::obstacle_distances`] in one heading from square `at` (a cell), square by square.
    #[inline]
    fn walk(&self, mut at: usize, heading: Heading) -> u32 {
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

/// The mines along every line of the field (rows, columns and both diagonals), one 64-bit
/// word a line, so that a sonar ray is a shift and a bit count. Walking a ray square by square
/// ends with a branch the predictor cannot guess (the ray's length), five times a step: that
/// cost more than all the arithmetic here, and more than keeping the words at each reset.
///
/// Cell `i` along a line (`x` on rows and diagonals, `y` on columns) is bit `i + 1`; the bits
/// just past both ends of the line are set too (the walls), so every ray meets a set bit.
#[derive(Debug, Clone)]
struct Lines {
    /// The rows (by `y`), then the columns (by `x`), then the anti-diagonals (`x + y`
    /// constant, by `x + y`), then the diagonals (`x − y` constant, by `x − y + height − 1`).
    words: Vec<u64>,
    /// `words` without mines: the walls alone.
    walls: Vec<u64>,
    height: usize,
    /// Where the columns, anti-diagonals and diagonals start in `words`.
    columns: usize,
    anti_diagonals: usize,
    diagonals: usize,
}

impl Lines {
    /// The longest side that fits: the line and its two walls in 64 bits.
    const MAX_SIDE: usize = 62;

    /// Words for a free field, or `None` if a side is longer than [`Lines::MAX_SIDE`].
    fn new(width: usize, height: usize) -> Option<Self> {
        if width > Self::MAX_SIDE || height > Self::MAX_SIDE {
            return None;
        }
        let columns = height;
        let anti_diagonals = columns + width;
        let diagonals = anti_diagonals + width + height - 1;
        let walls = |first: usize, last: usize| 1u64 << first | 1u64 << (last + 2);
        let mut words = Vec::with_capacity(diagonals + width + height - 1);
        words.extend((0..height).map(|_| walls(0, width - 1)));
        words.extend((0..width).map(|_| walls(0, height - 1)));
        // Both kinds of diagonal number k hold the cells with x in
        // [max(0, k − (height − 1)), min(width − 1, k)].
        let diagonal = |k: usize| walls(k.saturating_sub(height - 1), k.min(width - 1));
        words.extend((0..width + height - 1).map(diagonal));
        words.extend((0..width + height - 1).map(diagonal));
        Some(Self {
            walls: words.clone(),
            words,
            height,
            columns,
            anti_diagonals,
            diagonals,
        })
    }

    /// The four lines through cell `p` and its bit on each: row, column, anti-diagonal,
    /// diagonal.
    #[inline]
    fn through(&self, p: Position) -> [(usize, u32); 4] {
        // Positions are inside the field, whose sides are at most MAX_SIDE: bits fit in u32.
        let (x, y) = (p.x as u32 + 1, p.y as u32 + 1);
        [
            (p.y, x),
            (self.columns + p.x, y),
            (self.anti_diagonals + p.x + p.y, x),
            (self.diagonals + p.x + self.height - 1 - p.y, x),
        ]
    }

    #[inline]
    fn set_mine(&mut self, p: Position, mine: bool) {
        for (line, bit) in self.through(p) {
            if mine {
                self.words[line] |= 1 << bit;
            } else {
                self.words[line] &= !(1 << bit);
            }
        }
    }

    /// The distances from cell `p` to the nearest mine or wall in each heading, by
    /// [`Heading::index`].
    #[inline]
    fn obstacle_distances(&self, p: Position) -> [u32; 8] {
        // From bit `i`, the nearest set bit above it and below it; `1 ≤ i ≤ MAX_SIDE`, so
        // neither shift reaches 64.
        let ahead = |word: u64, i: u32| (word >> (i + 1)).trailing_zeros() + 1;
        let behind = |word: u64, i: u32| (word << (64 - i)).leading_zeros() + 1;
        let [row, column, anti, diagonal] =
            self.through(p).map(|(line, bit)| (self.words[line], bit));
        [
            behind(column.0, column.1),     // north: y decreases
            ahead(anti.0, anti.1),          // north-east: x increases on x + y constant
            ahead(row.0, row.1),            // east
            ahead(diagonal.0, diagonal.1),  // south-east: x increases on x − y constant
            ahead(column.0, column.1),      // south
            behind(anti.0, anti.1),         // south-west
            behind(row.0, row.1),           // west
            behind(diagonal.0, diagonal.1), // north-west
        ]
    }
}
