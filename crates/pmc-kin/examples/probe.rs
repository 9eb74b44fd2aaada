use pmc_kin::*;
fn main() {
    let p = PmcParams::default();
    let k = Kinematics::new(&p);
    for f in [1.0, 2.0, 3.0, 4.0] {
        let c = AdeptCycle::at_frequency(f);
        let tr = c.sample(2001).unwrap();
        let j = tr.to_joint(&k).unwrap();
        let mut cmax = 0.0f64;
        for x in tr.x() { let cfg = k.configuration(x).unwrap(); cmax = cmax.max(k.condition_number(&cfg)); }
        println!("f={f} peak speed {:?} peak acc {:?} cond {cmax:.1}", JointTrajectory::peak(j.psi_d()).as_slice(), JointTrajectory::peak(j.psi_dd()).as_slice());
    }
    let c = AdeptCycle::default();
    for t in [0.0, 0.25, 0.5] { let (x,_,_) = c.pose(t); let cfg = k.configuration(&x).unwrap(); println!("{t}: {:?} limb1 vt {:.3} elbow {:?} limb2 vt {:.3}", x.as_slice(), cfg.limbs[0].vartheta, cfg.limbs[0].elbow.as_slice(), cfg.limbs[1].vartheta); }
}
