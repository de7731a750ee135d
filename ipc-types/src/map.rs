//! `hapticd/map`: the perception's evidence map (SPEC §5.1), for viewers and drivers.
//! Fixed capacity, no heap types.
//!
//! The grid lies in the odometry frame, the frame the daemon's dead reckoning
//! integrates the twist in, so the cells never move between samples; the platform's
//! pose in that frame comes with each sample. A cell is coded as ROS's
//! `nav_msgs/OccupancyGrid` codes it: [`UNKNOWN`] (−1) for a cell with no evidence
//! either way, else the probability of occupancy in percent, 0 to 100.
//!
//! ```
//! use ipc_types::map::{MapSample, UNKNOWN};
//! let mut m = MapSample::default();
//! m.cols = 2;
//! m.rows = 1;
//! m.resolution_m = 0.1;
//! m.cells[1] = 90;
//! assert_eq!(m.cell(0, 0), Some(UNKNOWN));
//! assert_eq!(m.cell(1, 0), Some(90));
//! assert_eq!(m.cell(2, 0), None);
//! // With the platform at the origin of the odometry frame, facing +x, cell (1, 0)
//! // has its centre 0.15 m ahead and 0.05 m to the left.
//! let (x, y) = m.cell_in_base(1, 0);
//! assert!((x - 0.15).abs() < 1e-6 && (y - 0.05).abs() < 1e-6);
//! ```

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// Most cells in one sample: a 256 × 256 grid (8.96 m square at 3.5 cm).
pub const MAX_MAP_CELLS: usize = 256 * 256;

/// The code of a cell with no evidence.
pub const UNKNOWN: i8 = -1;

/// One snapshot of the evidence map.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("hapticd::MapSample")]
pub struct MapSample {
    /// Snapshot number, from 1.
    pub seq: u64,
    /// When the map was last updated (CLOCK_MONOTONIC ns).
    pub stamp_ns: u64,
    /// Sequence number of the newest range frame in it.
    pub range_seq: u32,
    /// Cells per row (along the odometry frame's x).
    pub cols: u16,
    /// Rows (along the odometry frame's y).
    pub rows: u16,
    /// Side of one square cell (m).
    pub resolution_m: f32,
    /// The odometry-frame position of the corner of cell (0, 0), the one with the
    /// smallest x and y (m).
    pub origin_x_m: f32,
    /// See `origin_x_m` (m).
    pub origin_y_m: f32,
    /// The platform's base frame in the odometry frame at `stamp_ns`: position (m).
    pub pose_x_m: f32,
    /// See `pose_x_m` (m).
    pub pose_y_m: f32,
    /// The platform's heading in the odometry frame (rad, counter-clockwise from +x).
    pub pose_heading_rad: f32,
    /// Cells at or above this code count as occupied for the collision model (percent).
    pub occupied_threshold: i8,
    /// Padding, always 0.
    pub reserved: [u8; 3],
    /// The cells, row by row from row 0, `cols · rows` of them; the rest are
    /// [`UNKNOWN`].
    pub cells: [i8; MAX_MAP_CELLS],
}

impl Default for MapSample {
    fn default() -> Self {
        Self {
            seq: 0,
            stamp_ns: 0,
            range_seq: 0,
            cols: 0,
            rows: 0,
            resolution_m: 0.0,
            origin_x_m: 0.0,
            origin_y_m: 0.0,
            pose_x_m: 0.0,
            pose_y_m: 0.0,
            pose_heading_rad: 0.0,
            occupied_threshold: 65,
            reserved: [0; 3],
            cells: [UNKNOWN; MAX_MAP_CELLS],
        }
    }
}

impl MapSample {
    /// The code of cell (`col`, `row`), or `None` outside the grid.
    pub fn cell(&self, col: usize, row: usize) -> Option<i8> {
        let (cols, rows) = (usize::from(self.cols), usize::from(self.rows));
        if col >= cols || row >= rows {
            return None;
        }
        self.cells.get(row * cols + col).copied()
    }

    /// The centre of cell (`col`, `row`) in the platform's base frame at `stamp_ns`
    /// (x forward, y left; m).
    pub fn cell_in_base(&self, col: usize, row: usize) -> (f32, f32) {
        let r = self.resolution_m;
        let x = self.origin_x_m + (col as f32 + 0.5) * r - self.pose_x_m;
        let y = self.origin_y_m + (row as f32 + 0.5) * r - self.pose_y_m;
        let (s, c) = self.pose_heading_rad.sin_cos();
        (c * x + s * y, -s * x + c * y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_placed_in_the_base_frame_through_the_pose() {
        let mut m = MapSample {
            cols: 10,
            rows: 10,
            resolution_m: 0.1,
            origin_x_m: -0.5,
            origin_y_m: -0.5,
            pose_x_m: 0.2,
            pose_y_m: 0.0,
            pose_heading_rad: std::f32::consts::FRAC_PI_2,
            ..MapSample::default()
        };
        m.cells[9 * 10 + 7] = 100;
        // Cell (7, 9) has its centre at (0.25, 0.45) in the odometry frame; the platform
        // is at (0.2, 0) facing +y, so the cell is 0.45 m ahead and 0.05 m to its right.
        let (x, y) = m.cell_in_base(7, 9);
        assert!(
            (x - 0.45).abs() < 1e-6 && (y + 0.05).abs() < 1e-6,
            "{x} {y}"
        );
        assert_eq!(m.cell(7, 9), Some(100));
        assert_eq!(m.cell(10, 0), None);
        assert_eq!(m.cell(0, 10), None);
    }

    #[test]
    fn the_payload_is_fixed_size() {
        assert!(std::mem::size_of::<MapSample>() < 70_000);
        assert_eq!(std::mem::align_of::<MapSample>(), 8);
    }
}
