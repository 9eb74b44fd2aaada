//! Statistics of a run: [`RunPeaks`] over the whole run (what the controller commands), [`Stats`]
//! over the steady-state cycle (what the plant gets).

use pmc_kin::Joints;

/// Per motor over the whole run: the largest commanded `|tau|` (N m) and `|psi_d|` (rad/s) and
/// the time of each (s, first occurrence).
#[derive(Default)]
pub(super) struct RunPeaks {
    pub(super) torque: [f64; 4],
    pub(super) torque_time: [f64; 4],
    pub(super) speed: [f64; 4],
    pub(super) speed_time: [f64; 4],
}

impl RunPeaks {
    pub(super) fn add(&mut self, t: f64, tau_commanded: &Joints, psi_d: &Joints) {
        for m in 0..4 {
            if tau_commanded[m].abs() > self.torque[m] {
                self.torque[m] = tau_commanded[m].abs();
                self.torque_time[m] = t;
            }
            if psi_d[m].abs() > self.speed[m] {
                self.speed[m] = psi_d[m].abs();
                self.speed_time[m] = t;
            }
        }
    }
}

#[derive(Default)]
pub(super) struct Stats {
    pub(super) count: usize,
    pub(super) max_tau: Joints,
    /// Time of each motor's largest applied `|tau|` (s).
    pub(super) max_tau_time: [f64; 4],
    pub(super) sq_tau: Joints,
    pub(super) max_speed: Joints,
    pub(super) joint_max: Joints,
    pub(super) pos_max: f64,
    pub(super) pos_sq: f64,
    pub(super) ori_max: f64,
    pub(super) ori_sq: f64,
    pub(super) over_torque: usize,
    pub(super) over_speed: usize,
    pub(super) observer: f64,
}

impl Stats {
    /// Note the time of a new largest applied `|tau|` (before [`Stats::add`] takes it in).
    pub(super) fn add_peak_time(&mut self, t: f64, tau: &Joints) {
        for m in 0..4 {
            if tau[m].abs() > self.max_tau[m] {
                self.max_tau_time[m] = t;
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn add(
        &mut self,
        tau: &Joints,
        psi_d: &Joints,
        err: &Joints,
        pos: f64,
        ori: f64,
        over_t: bool,
        over_s: bool,
    ) {
        self.count += 1;
        self.max_tau = self.max_tau.zip_map(tau, |a, b| a.max(b.abs()));
        self.sq_tau += tau.component_mul(tau);
        self.max_speed = self.max_speed.zip_map(psi_d, |a, b| a.max(b.abs()));
        self.joint_max = self.joint_max.zip_map(err, |a, b| a.max(b.abs()));
        self.pos_max = self.pos_max.max(pos);
        self.pos_sq += pos * pos;
        self.ori_max = self.ori_max.max(ori);
        self.ori_sq += ori * ori;
        self.over_torque += usize::from(over_t);
        self.over_speed += usize::from(over_s);
    }
}
