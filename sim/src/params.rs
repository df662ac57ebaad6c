//! Every physical parameter of the twin, with its default and the reason for it.
//!
//! One struct, so a change is one diff and `docs/twin.md` can list them all. Once the twin
//! matches the paper (docs/twin.md), these defaults are frozen: a later change is recorded
//! there with its reason, and the benchmarks are rerun for every strategy.

/// Physics of the bed, pillows, clutter and the pinch grasp. Lengths in metres, masses in
/// kilograms, forces in newtons, angles in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicsParams {
    /// Physics step. 1/120 s resolves a gripper sliding at ≤ 0.2 m/s to < 2 mm per step.
    pub dt_s: f32,
    /// Solver iterations per step: 4 keeps stacked cells stable at this step size.
    pub solver_iterations: usize,
    /// Blanket on the bed base: cotton, μ ≈ 0.6.
    pub bed_friction: f32,
    /// Polyester pillowcase on a cotton blanket: μ ≈ 0.45 (textile-on-textile tables 0.4-0.6).
    pub pillow_friction: f32,
    /// A miniature pillow of cotton filling: ≈ 0.15 kg (13 × 20 × 7 cm at ~80 kg/m³).
    pub pillow_mass_kg: f32,
    /// Filling cells along the long edge and the short edge: 3 × 2 lets the pillow bend and
    /// twist under a pull without the cost of a finer mesh.
    pub cells_along_length: usize,
    pub cells_along_width: usize,
    /// Gap between neighbouring cells (keeps their colliders apart; the joints hold them).
    pub cell_gap_m: f32,
    /// Stiffness of the joints between cells: natural frequency and damping of the soft
    /// constraint. 200 Hz keeps the filling in one piece at a 1/120 s step while letting it
    /// flex by a millimetre or two; the pillowcase's slack, not the filling, carries most of the
    /// deformation the paper saw (tuned in docs/twin.md).
    pub cell_joint_hz: f32,
    pub cell_joint_damping: f32,
    /// How far the pillowcase can shift over the filling before it drags it, each way along
    /// the pillow's axes: the fabric's slack (paper Sec. 5.2: changes below ~1 cm often only
    /// deformed the pillowcase). 2.5 mm each way, with the grip's give, gives the dead zone of
    /// docs/twin.md.
    pub case_slack_m: f32,
    /// How far the pillowcase can turn over the filling before it turns it (paper: changes
    /// below ~15° often only deformed the pillowcase); 1.5° each way, with the grip's own
    /// compliance, reproduces it (docs/twin.md).
    pub case_slack_rad: f32,
    /// Friction between case and filling, as the force the case needs to slide over it: the
    /// case stays where it was left instead of flapping back.
    pub case_friction_n: f32,
    /// Mass of the pillowcase (polyester, ~20 g for this size).
    pub case_mass_kg: f32,
    /// Pinch grasp: the fingers gather fabric in a region this wide (each way) around the
    /// grasp point; the share of that region that lies over the pillow sets the grip.
    pub pinch_reach_m: f32,
    /// Force and torque a full pinch holds before the fabric slips out of the fingers.
    pub pinch_max_force_n: f32,
    pub pinch_max_torque_nm: f32,
    /// The grip's stiffness and damping, linear and angular: how far the fabric gives in the
    /// fingers before it holds (≈ 1.5 mm and ≈ 1° under a pillow's sliding friction).
    pub pinch_stiffness_n_m: f32,
    pub pinch_damping_n_s_m: f32,
    pub pinch_stiffness_nm_rad: f32,
    pub pinch_damping_nm_s_rad: f32,
    /// Fabric slid this far out of the fingers is lost (the grasp slipped).
    pub pinch_pull_out_m: f32,
    /// Opening (1 = open) below which closing fingers have met the fabric.
    pub pinch_opening: f64,
    /// Toy density: hollow plastic toys, ~300 kg/m³ effective.
    pub toy_density: f32,
    pub toy_friction: f32,
    /// Blanket folds: thin slabs chained by ball joints, ~0.02 kg each.
    pub fold_mass_kg: f32,
    /// A body is at rest below this speed (the fast clock idles when everything is).
    pub rest_speed_m_s: f32,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        PhysicsParams {
            dt_s: 1.0 / 120.0,
            solver_iterations: 4,
            bed_friction: 0.6,
            pillow_friction: 0.45,
            pillow_mass_kg: 0.15,
            cells_along_length: 3,
            cells_along_width: 2,
            cell_gap_m: 0.004,
            cell_joint_hz: 200.0,
            cell_joint_damping: 1.0,
            case_slack_m: 0.0025,
            case_slack_rad: 1.5f32.to_radians(),
            case_friction_n: 0.3,
            case_mass_kg: 0.02,
            pinch_reach_m: 0.02,
            pinch_max_force_n: 4.0,
            pinch_max_torque_nm: 0.12,
            pinch_stiffness_n_m: 3000.0,
            pinch_damping_n_s_m: 40.0,
            pinch_stiffness_nm_rad: 15.0,
            pinch_damping_nm_s_rad: 0.2,
            pinch_pull_out_m: 0.02,
            pinch_opening: 0.45,
            toy_density: 300.0,
            toy_friction: 0.5,
            fold_mass_kg: 0.02,
            rest_speed_m_s: 0.002,
        }
    }
}
