//! The configuration- and speed-dependent terms of eq. (4) of the paper, summed over the bodies
//! in one pass (the hot path of inverse and forward dynamics, [`BodySet::dynamic_terms`]):
//!
//! - the mass matrix `I(Psi) = sum T_i' M_i T_i` (kg m^2), with the body's mass matrix
//!   `M_i = diag(I_i, m_i 1)` at its centre of mass;
//! - the velocity-product (Coriolis and centrifugal) force
//!   `C(Psi, Psi_dot) Psi_dot = sum T_i' (M_i T_i_dot Psi_dot + W_i M_i t_i)` (N m);
//! - the generalised weight `gamma = sum T_i' w_i^G` (N m), `w_i^G = [0; m_i g]`.
//!
//! In the factored form of [`BodyState`] (`T_i = [k omega_row; V]`, fixed axis `k`) these are
//! `I = sum J_k omega_row' omega_row + m V' V`, `C Psi_dot = sum omega_row' J_k omega_dot_b +
//! m V' a_b` with `(omega_dot_b, a_b) = T_i_dot Psi_dot` ([`BodySet::acceleration_bias`]), and
//! `gamma = sum m V' g`; the gyroscopic term `T_i' W_i M_i t_i` vanishes about a fixed axis.
//! Screws and nut assemblies with their centre of mass on their axis have a constant `T_i`: they
//! add a constant to `I` and `gamma` (computed once, [`BodySet::new`]) and nothing to
//! `C Psi_dot`.

use nalgebra::{Matrix3x4, Matrix4, RowVector4, Vector3};

use pmc_kin::{Configuration, Joints};

use super::motion::{limb_axes, BodyState, Rates};
use super::BodySet;

/// The terms of eq. (4) at one state ([`BodySet::dynamic_terms`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DynamicTerms {
    /// Mass matrix `I(Psi)` (kg m^2).
    pub mass: Matrix4<f64>,
    /// Velocity-product (Coriolis and centrifugal) force `C(Psi, Psi_dot) Psi_dot` (N m).
    pub velocity_product: Joints,
    /// Generalised weight `gamma` (N m): the motors hold the robot with `-gamma`.
    pub gamma: Joints,
}

/// What [`BodySet::body_bias`] and [`BodySet::add_body`] need besides the body.
struct BiasContext<'a> {
    cfg: &'a Configuration,
    v: &'a Rates<f64>,
    a: &'a Rates<f64>,
    psi_d: &'a Joints,
    gravity: &'a Vector3<f64>,
}

impl BodySet {
    /// The bodies whose twist-shaping matrix does not depend on the configuration: mark them
    /// `fixed`, store their states and sum their constant `T_i' M_i T_i` into `fixed_mass` and
    /// `m_i V_i'` into `fixed_weight`.
    pub(super) fn add_fixed_bodies(&mut self) {
        let drive = self.drive_rows();
        for b in 0..6 {
            if !self.com_on_axis[b] {
                continue;
            }
            // Screw: [e_b; 0]; nut assembly: [e chi_row; e u_row] (k x rho = 0).
            let (axis, omega_row, velocity) = if b < 4 {
                let mut w = RowVector4::zeros();
                w[b] = 1.0;
                (limb_axes(b / 2).0, w, Matrix3x4::zeros())
            } else {
                let e = limb_axes(b - 4).0;
                (e, drive.chi[b - 4], e * drive.u[b - 4])
            };
            let st = BodyState {
                axis,
                rho: self.bodies[b].com,
                axial_inertia: self.axial[b],
                omega_row,
                velocity,
            };
            let m = self.bodies[b].mass;
            self.fixed[b] = true;
            self.fixed_states[b] = st;
            self.fixed_mass +=
                omega_row.transpose() * omega_row * self.axial[b] + velocity.tr_mul(&velocity) * m;
            self.fixed_weight += velocity.transpose() * m;
        }
    }

    /// The configuration- and speed-dependent terms of eq. (4) in one pass over the bodies:
    /// the mass matrix `I = sum T_i' M_i T_i` (kg m^2), the velocity-product force
    /// `C Psi_dot = sum omega_row' J_k omega_dot_b + m V' a_b` and the generalised weight
    /// `gamma = sum m V' g` (N m), with `T_i = [k omega_row; V]` and `(omega_dot_b, a_b) =
    /// T_i_dot Psi_dot` ([`BodySet::acceleration_bias`]).
    ///
    /// Nothing is stored per body: this is the hot path of inverse and forward dynamics. The
    /// `fixed` bodies add the constant `fixed_mass` and `fixed_weight g`; the screws, nuts and
    /// arms of limb `i` move with its two motors only (their rows vanish outside columns
    /// `2i, 2i+1`) and add to that 2x2 diagonal block; forearms and peppermill couple all four.
    pub fn dynamic_terms(
        &self,
        cfg: &Configuration,
        psi_d: &Joints,
        gravity: &Vector3<f64>,
    ) -> DynamicTerms {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, the one feature `dynamic_terms_avx2` is compiled for.
            return unsafe { self.dynamic_terms_avx2(cfg, psi_d, gravity) };
        }
        self.dynamic_terms_portable(cfg, psi_d, gravity)
    }

    /// [`BodySet::dynamic_terms`] compiled for AVX2 (wider vectors for the small matrix
    /// products), chosen at run time. No fused multiply-add and no reassociation: the results
    /// are bit for bit those of the portable build.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn dynamic_terms_avx2(
        &self,
        cfg: &Configuration,
        psi_d: &Joints,
        gravity: &Vector3<f64>,
    ) -> DynamicTerms {
        self.dynamic_terms_portable(cfg, psi_d, gravity)
    }

    #[inline(always)]
    fn dynamic_terms_portable(
        &self,
        cfg: &Configuration,
        psi_d: &Joints,
        gravity: &Vector3<f64>,
    ) -> DynamicTerms {
        let jinv = self.kin.jacobian_inverse(cfg);
        let r = self.rate_rows(cfg, &jinv);
        let (v, a) = self.rate_bias(cfg, &jinv, psi_d);
        let mut t = DynamicTerms {
            mass: self.fixed_mass,
            velocity_product: Joints::zeros(),
            gamma: self.fixed_weight * gravity,
        };
        let at = BiasContext {
            cfg,
            v: &v,
            a: &a,
            psi_d,
            gravity,
        };
        self.for_each_moving_body(
            &r,
            #[inline(always)]
            |b, omega, origin| {
                if b < 8 {
                    self.add_body::<2>(&mut t, &at, b, omega, origin)
                } else {
                    self.add_body::<4>(&mut t, &at, b, omega, origin)
                }
            },
        );
        t
    }

    /// Add body `b` (rate rows `omega`, `origin`) to `t` over its motor columns (`N = 2`: the
    /// two of its limb; `N = 4`: all): `J_k omega_row' omega_row + m V' V`,
    /// `omega_row' J_k omega_dot + m V' a` and `m V' g`.
    #[inline(always)]
    fn add_body<const N: usize>(
        &self,
        t: &mut DynamicTerms,
        at: &BiasContext,
        b: usize,
        omega: RowVector4<f64>,
        origin: Matrix3x4<f64>,
    ) {
        let s = self.body_state(at.cfg, b, omega, origin);
        let (wd, acc) = Self::body_bias(b, &s, at.v, at.a, at.psi_d);
        let m = self.bodies[b].mass;
        let c = if N == 4 { 0 } else { 2 * Self::drive_of(b) };
        let w = s.omega_row.fixed_columns::<N>(c);
        let vel = s.velocity.fixed_columns::<N>(c);
        let mut mass = t.mass.fixed_view_mut::<N, N>(c, c);
        mass += w.tr_mul(&w) * s.axial_inertia + vel.tr_mul(&vel) * m;
        let mut vp = t.velocity_product.fixed_rows_mut::<N>(c);
        vp += w.transpose() * (s.axial_inertia * wd) + vel.tr_mul(&(acc * m));
        let mut g = t.gamma.fixed_rows_mut::<N>(c);
        g += vel.tr_mul(&(at.gravity * m));
    }

    /// The limb (0, 1) whose motors alone move body `b` (0-7: screws, nuts, arms).
    #[inline(always)]
    fn drive_of(b: usize) -> usize {
        match b {
            0..=3 => b / 2,
            _ => b % 2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pmc_kin::{AdeptCycle, PmcParams};

    /// The AVX2 build of `dynamic_terms` gives exactly the portable build's numbers.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_build_is_bit_identical() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let set = BodySet::new(&PmcParams::default());
        let g = Vector3::new(0.0, 0.0, -9.80665);
        let cycle = AdeptCycle::at_frequency(3.0);
        for k in 0..50 {
            let (x, xd, xdd) = cycle.pose(cycle.period() * k as f64 / 50.0);
            let js = set.kin.joint_state(&x, &xd, &xdd).unwrap();
            let cfg = set.kin.configuration(&x).unwrap();
            // SAFETY: AVX2 checked above.
            let fast = unsafe { set.dynamic_terms_avx2(&cfg, &js.psi_d, &g) };
            assert_eq!(
                fast,
                set.dynamic_terms_portable(&cfg, &js.psi_d, &g),
                "sample {k}"
            );
        }
    }
}
