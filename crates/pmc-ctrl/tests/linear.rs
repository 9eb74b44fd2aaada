use pmc_ctrl::drive::*;
use pmc_ctrl::lqr::*;
use pmc_kin::{PmcParams, Pose};

#[test]
#[ignore]
fn explore() {
    let params = PmcParams::default();
    for opt in [DriveOptions::own_bodies(), DriveOptions::with_limb_inertia_at(Pose::new(0.30, 0.30, -0.42, std::f64::consts::FRAC_PI_2))] {
        let m = DriveModels::new(&params, &opt).unwrap();
        for d in &m.drives { println!("M = {} own {} limb {} Md {}", d.m, d.m_own, d.m_limb, d.m_outputs()); }
        for f in [1.0, 2.0, 3.0, 4.0] {
            let c = LqrController::from_models(&m, f, &LqrWeights::default()).unwrap();
            println!("f {f}: poles {:?}\n K {}", c.drives[0].poles.iter().map(|z| (z.re/(2.0*std::f64::consts::PI), z.im/(2.0*std::f64::consts::PI))).collect::<Vec<_>>(), c.drives[0].k);
        }
    }
}
