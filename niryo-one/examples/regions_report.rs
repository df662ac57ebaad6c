//! Prints R_P and R_A for the example bed and for the site file's bed, with areas, timings and
//! an ASCII map. Run in release: `cargo run -p niryo-one --release --example regions_report`.

use niryo_one::regions::{BedGeometry, RegionParams, Regions, compute_regions};
use std::time::Instant;

fn report(name: &str, bed: &BedGeometry, params: &RegionParams) {
    let start = Instant::now();
    let regions: Regions = match compute_regions(bed, params) {
        Ok(r) => r,
        Err(e) => {
            println!("{name}: {e}");
            return;
        }
    };
    let elapsed = start.elapsed();
    let (nx, ny) = regions.placeable.dimensions();
    println!(
        "{name}: {nx} x {ny} cells of {:.1} cm, computed in {:.0} ms",
        params.resolution_m * 100.0,
        elapsed.as_secs_f64() * 1e3
    );
    println!(
        "  bed {:.4} m², R_P {:.4} m² ({:.0} %), R_A {:.4} m² ({:.0} %)",
        bed.area_m2(),
        regions.placeable.area_m2(),
        100.0 * regions.placeable.area_m2() / bed.area_m2(),
        regions.accessible.area_m2(),
        100.0 * regions.accessible.area_m2() / bed.area_m2()
    );
    println!(
        "  outline vertices: R_P {}, R_A {}",
        regions.placeable.outline_in_robot().len(),
        regions.accessible.outline_in_robot().len()
    );
    println!(
        "  map (rows: robot x from far edge to near edge; columns: y from +{:.3} to -{:.3}; P = R_P, a = R_A only)",
        bed.length_m / 2.0,
        bed.length_m / 2.0
    );
    let step = (0.025 / params.resolution_m).round().max(1.0) as usize;
    for ix in (0..nx).rev().step_by(step) {
        let row: String = (0..ny)
            .rev()
            .step_by(step)
            .map(|iy| {
                if regions.placeable.cell(ix, iy) {
                    'P'
                } else if regions.accessible.cell(ix, iy) {
                    'a'
                } else {
                    '.'
                }
            })
            .collect();
        let [x, _] = regions.placeable.cell_centre_in_robot(ix, 0);
        println!("  x={x:5.3} {row}");
    }
}

fn main() {
    let params = RegionParams::paper_default();
    let example = BedGeometry {
        width_m: 0.50,
        length_m: 0.75,
        centre_x_m: 0.35,
        centre_y_m: 0.0,
        yaw_rad: 0.0,
        top_z_m: 0.0,
    };
    let site = BedGeometry {
        centre_x_m: 0.37,
        top_z_m: -0.02,
        ..example
    };
    let far_edge = RegionParams {
        drag_grasp_offset_m: 0.10,
        ..params.clone()
    };
    report(
        "example bed (x 0.10..0.60, top z 0.00), drag at the near side",
        &example,
        &params,
    );
    report("example bed, drag at the far edge (+0.10 m)", &example, &far_edge);
    report(
        "deploy/site.toml bed (x 0.12..0.62, top z -0.02), drag at the near side",
        &site,
        &params,
    );
    report(
        "deploy/site.toml bed, drag at the far edge (+0.10 m)",
        &site,
        &far_edge,
    );
}
