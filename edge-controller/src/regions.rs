//! The regions the edge validates against and announces: R_P (where a Pillow Move can start or
//! end) and R_A (where a pillow can at least be dragged from), computed once at start with
//! `niryo_one::regions` for the site's bed, the tool and one pillow height.
//!
//! The grid is the authority for every check ([`EdgeRegions::in_placeable`]); the polygons in
//! the hello ([`EdgeRegions::announcement`]) are simplified outlines for the host's planning and
//! display. Pure computation: no I/O.

use niryo_one::regions::{BedGeometry, RegionError, RegionParams, Regions, compute_regions};
use niryo_one::tool::Tool;
use pillow_protocol::edge_to_host;
use pillow_protocol::geometry::PolygonInRobot;
use pillow_protocol::site::Bed;

/// R_P and R_A on a grid over the bed, with what they were computed for.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeRegions {
    pub params: RegionParams,
    pub grids: Regions,
}

impl EdgeRegions {
    /// Computes the regions for `bed`, `tool` and pillows `pillow_height_m` high, on a grid of
    /// about `resolution_m` (the paper's other parameters: `RegionParams::paper_default`).
    /// Takes a fraction of a second at 1 cm: run it off the async runtime.
    pub fn compute(
        bed: &Bed,
        tool: Tool,
        pillow_height_m: f64,
        resolution_m: f64,
    ) -> Result<EdgeRegions, RegionError> {
        let params = RegionParams {
            tool,
            pillow_height_m,
            resolution_m,
            ..RegionParams::paper_default()
        };
        let grids = compute_regions(&BedGeometry::from(bed), &params)?;
        Ok(EdgeRegions { params, grids })
    }

    /// Is the robot-frame point in R_P?
    pub fn in_placeable(&self, x_m: f64, y_m: f64) -> bool {
        self.grids.placeable.contains(x_m, y_m)
    }

    /// Is the robot-frame point in R_A?
    pub fn in_accessible(&self, x_m: f64, y_m: f64) -> bool {
        self.grids.accessible.contains(x_m, y_m)
    }

    /// The regions as the hello announces them: one outline each, simplified to half a cell.
    pub fn announcement(&self) -> edge_to_host::Regions {
        let [sx, sy] = self.grids.placeable.cell_size_m();
        let tolerance_m = 0.5 * sx.min(sy);
        let outline = |grid: &niryo_one::regions::RegionGrid| {
            let vertices_m = grid.polygon_in_robot(tolerance_m);
            if vertices_m.is_empty() {
                Vec::new()
            } else {
                vec![PolygonInRobot { vertices_m }]
            }
        };
        edge_to_host::Regions {
            pillow_height_m: self.params.pillow_height_m,
            resolution_m: self.params.resolution_m,
            accessible: outline(&self.grids.accessible),
            placeable: outline(&self.grids.placeable),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pillow_protocol::site::Site;

    #[test]
    fn paper_site_regions_and_their_outlines_agree() {
        let site = Site::paper_default();
        let regions = EdgeRegions::compute(&site.bed, Tool::Gripper1, 0.065, 0.025).unwrap();
        assert!(regions.grids.placeable.is_subset_of(&regions.grids.accessible));
        // in front of the base, near the bed's edge: placeable; far side: neither
        assert!(regions.in_placeable(0.25, 0.0));
        assert!(!regions.in_accessible(0.60, 0.30));
        assert!(!regions.in_accessible(f64::NAN, 0.0));
        let hello = regions.announcement();
        assert_eq!(hello.placeable.len(), 1);
        assert!(hello.in_placeable(0.25, 0.0));
        assert!(hello.in_accessible(0.25, 0.0));
        assert!((hello.resolution_m - 0.025).abs() < 1e-12);
        let err = EdgeRegions::compute(&site.bed, Tool::Gripper1, -1.0, 0.025).unwrap_err();
        assert!(err.to_string().contains("pillow_height_m"), "{err}");
    }
}
