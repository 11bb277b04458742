//! Physical and operational faults, through the C ABI of the packaged FMUs, with the
//! behaviour docs/robustness.md documents:
//!
//! - the magnet pulled onto the track: contact (output `contact` = 1), the gap held at
//!   `gap_min`, every output finite, every step fmi2OK; unpowered it lands on its skids;
//! - the controller asked for more than the supply: `u` clipped at exactly ±`u_max`;
//! - a sensor input stuck at NaN (every Real input of every FMU): fmi2SetReal answers
//!   fmi2Error with a message naming the input, the value is not stored, the instance is in
//!   the error state (fmi2DoStep refused), fmi2Reset brings it back;
//! - an enormous step or an input that drives the state to infinity: fmi2Error with a
//!   message, at once, and the instance recovers after fmi2Reset;
//! - two versions of the plant (different GUIDs, different binaries) in one process, and the
//!   same FMU loaded 100 times in one process.

mod common;

use maglev_cli::abi::{self, Causality, Loaded, Slave, Ty};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::OnceLock;

const H: f64 = 1e-4;

// ---------------------------------------------------------------------------------------------
// Log capture (the fmi crate's logger forwards to `log` with the instance name as target)
// ---------------------------------------------------------------------------------------------

use common::log_capture;

/// Error messages logged so far by the instance `name` (and forget them).
fn errors_of(name: &str) -> Vec<String> {
    log_capture::take(name).into_iter().filter(|m| m.level == log::Level::Error).map(|m| m.text).collect()
}

fn libs() -> &'static [Loaded] {
    static LIBS: OnceLock<Vec<Loaded>> = OnceLock::new();
    LIBS.get_or_init(|| {
        log_capture::install();
        common::fmus();
        abi::packaged_fmus(&maglev_cli::package::fmu_dir()).iter().map(|p| abi::load(p).unwrap()).collect()
    })
}

fn lib(id: &str) -> &'static Loaded {
    libs().iter().find(|l| l.id() == id).unwrap_or_else(|| panic!("{id}.fmu is not in target/fmu"))
}

fn all_libs() -> Vec<&'static Loaded> {
    libs().iter().collect()
}

fn name(s: &Slave) -> String {
    s.name.to_str().unwrap().to_string()
}

fn all_outputs_finite(s: &Slave) {
    for v in s.lib.md.select(Ty::Real, Causality::Output) {
        let x = s.real(&v.name).unwrap();
        assert!(x.is_finite(), "{}: output {} = {x}", s.lib.id(), v.name);
    }
}

// ---------------------------------------------------------------------------------------------
// The magnet touching the track, and landing
// ---------------------------------------------------------------------------------------------

#[test]
fn magnet_pulled_onto_the_track_touches_at_gap_min_and_nothing_becomes_nan() {
    let p = lib("MaglevPlant");
    let s = Slave::new(p, "fault-contact", false).unwrap();
    s.initialize(0.0).unwrap();
    let gap_min = p.md.var("gap_min").unwrap().start_f64().unwrap();
    // 60 V instead of the ~4.8 V of equilibrium: the flux and the force grow until the pole
    // faces hit the track.
    s.set("u", 60.0).unwrap();
    let mut t = 0.0;
    let mut first_contact = None;
    for k in 0..4000 {
        assert_eq!(s.do_step(t, H), abi::OK, "step {k}");
        t += H;
        all_outputs_finite(&s);
        let gap = s.real("gap").unwrap();
        assert!(gap >= gap_min - 1e-12, "step {k}: gap {gap} below gap_min {gap_min}");
        if s.integer("contact").unwrap() == 1 && first_contact.is_none() {
            first_contact = Some(k);
        }
    }
    let k = first_contact.expect("the magnet never touched the track");
    assert!(k > 10, "contact after {k} steps: the magnet cannot reach the track at once");
    assert_eq!(s.integer("contact").unwrap(), 1, "the held contact was released although the force still pulls");
    assert!((s.real("gap").unwrap() - gap_min).abs() < 1e-12, "gap {} != gap_min {gap_min}", s.real("gap").unwrap());
    // Held: magnet and track move together (zero relative velocity).
    let dv = s.real("v_magnet").unwrap() - s.real("v_track").unwrap();
    assert!(dv.abs() < 1e-9, "relative velocity {dv} in held contact");
    // Demagnetize (-60 V until the flux is gone, then 0 V): the weight pulls the magnet
    // off the track again.
    let mut released = false;
    for _ in 0..30_000 {
        let u = if s.real("B").unwrap() > 0.0 { -60.0 } else { 0.0 };
        s.set("u", u).unwrap();
        assert_eq!(s.do_step(t, H), abi::OK);
        t += H;
        all_outputs_finite(&s);
        if s.integer("contact").unwrap() != 1 {
            released = true;
            break;
        }
    }
    assert!(released, "the magnet stayed on the track without flux");
}

#[test]
fn unpowered_magnet_lands_on_its_skids_at_gap_land() {
    let p = lib("MaglevPlant");
    let s = Slave::new(p, "fault-landing", false).unwrap();
    s.initialize(0.0).unwrap();
    let gap_land = p.md.var("gap_land").unwrap().start_f64().unwrap();
    let mut t = 0.0;
    for _ in 0..10_000 {
        assert_eq!(s.do_step(t, H), abi::OK);
        t += H;
        all_outputs_finite(&s);
        assert!(s.real("gap").unwrap() <= gap_land + 1e-12);
    }
    assert_eq!(s.integer("contact").unwrap(), 2);
    assert!((s.real("gap").unwrap() - gap_land).abs() < 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Voltage saturation
// ---------------------------------------------------------------------------------------------

/// Controller output `u` after one sample with the given measurements and supply limit.
fn controller_u(u_max: f64, gap: f64, b: f64) -> f64 {
    let c = lib("LevitationController");
    let s = Slave::new(c, "fault-saturation", false).unwrap();
    s.set("u_max", u_max).unwrap();
    s.set("gap", gap).unwrap();
    s.set("B", b).unwrap();
    s.initialize(0.0).unwrap();
    assert_eq!(s.do_step(0.0, H), abi::OK);
    s.real("u").unwrap()
}

#[test]
fn controller_voltage_is_clipped_at_plus_minus_u_max() {
    // Far below the set-point with no flux: the law asks for a large positive voltage.
    let demand_up = controller_u(1e4, 0.008, 0.0);
    assert!(demand_up > 20.0, "the test needs a demand above the limit, got {demand_up} V");
    assert_eq!(controller_u(20.0, 0.008, 0.0), 20.0);
    // Far too close with a strong flux: it asks for a large negative voltage.
    let demand_down = controller_u(1e4, 0.001, 0.6);
    assert!(demand_down < -20.0, "the test needs a demand below -limit, got {demand_down} V");
    assert_eq!(controller_u(20.0, 0.001, 0.6), -20.0);
    // Within the limit nothing is clipped.
    let small = controller_u(1e4, 0.005, 0.1521);
    assert!(small.abs() < 20.0);
    assert_eq!(controller_u(20.0, 0.005, 0.1521), small);
}

// ---------------------------------------------------------------------------------------------
// A sensor stuck at NaN, for every Real input of every FMU
// ---------------------------------------------------------------------------------------------

#[test]
fn an_input_stuck_at_nan_is_an_error_with_a_message_and_reset_recovers() {
    for l in all_libs() {
        for v in l.md.select(Ty::Real, Causality::Input) {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let s = Slave::new(l, &format!("nan-{}-{}", l.id(), v.name), false).unwrap();
                s.initialize(0.0).unwrap();
                assert_eq!(s.do_step(0.0, H), abi::OK);
                let before = s.real(&v.name).unwrap();
                errors_of(&name(&s));
                assert_eq!(s.set_real(&[v.vr], &[bad]), abi::ERROR, "{}: {} = {bad} accepted", l.id(), v.name);
                let msgs = errors_of(&name(&s));
                assert!(
                    msgs.iter().any(|m| m.contains(&format!("'{}'", v.name)) && m.contains(&bad.to_string())),
                    "{}: no error message naming '{}' and {bad}: {msgs:?}",
                    l.id(),
                    v.name
                );
                // Not stored; the instance is in the error state: getting is allowed, stepping is not.
                assert_eq!(s.real(&v.name).unwrap().to_bits(), before.to_bits());
                assert_eq!(s.do_step(H, H), abi::ERROR, "{}: fmi2DoStep allowed after fmi2Error", l.id());
                assert_eq!(unsafe { l.b.fmi2Reset(s.c) }, abi::OK);
                s.initialize(0.0).unwrap();
                assert_eq!(s.do_step(0.0, H), abi::OK, "{}: no recovery after fmi2Reset", l.id());
                all_outputs_finite(&s);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Enormous steps, inputs that would make the state infinite
// ---------------------------------------------------------------------------------------------

#[test]
fn enormous_steps_are_refused_at_once_and_the_instance_recovers() {
    // 1e4 s at h_max = 1e-4 s: 1e8 substeps, above the limit of 2e7.
    for (id, h) in [
        ("MaglevPlant", 1e4),
        ("MaglevPlant", 1e300),
        ("LevitationController", 1e4),
        ("LevitationController", 1e300),
        ("LevitationController", f64::MAX),
    ] {
        let l = lib(id);
        let s = Slave::new(l, &format!("huge-{id}-{h}"), false).unwrap();
        s.initialize(0.0).unwrap();
        errors_of(&name(&s));
        // Before the fix the controller's sample count overflowed for h = 1e300 and the call
        // never returned; a regression hangs this test.
        assert_eq!(s.do_step(0.0, h), abi::ERROR, "{id}: h = {h}");
        let msgs = errors_of(&name(&s));
        assert!(msgs.iter().any(|m| m.contains("shorter step")), "{id}: {msgs:?}");
        assert_eq!(unsafe { l.b.fmi2Reset(s.c) }, abi::OK);
        s.initialize(0.0).unwrap();
        assert_eq!(s.do_step(0.0, H), abi::OK);
    }
}

#[test]
fn an_input_that_drives_the_plant_to_infinity_is_an_error_not_nan() {
    let l = lib("MaglevPlant");
    let s = Slave::new(l, "fault-infinite-force", false).unwrap();
    s.initialize(0.0).unwrap();
    s.set("F_magnet", 1e308).unwrap();
    errors_of(&name(&s));
    let mut t = 0.0;
    let mut status = abi::OK;
    for _ in 0..100 {
        status = s.do_step(t, H);
        if status != abi::OK {
            break;
        }
        all_outputs_finite(&s);
        t += H;
    }
    assert_eq!(status, abi::ERROR, "1e308 N on the magnet never failed");
    let msgs = errors_of(&name(&s));
    assert!(msgs.iter().any(|m| m.contains("non-finite") || m.contains("became")), "{msgs:?}");
    assert_eq!(unsafe { l.b.fmi2Reset(s.c) }, abi::OK);
    s.initialize(0.0).unwrap();
    assert_eq!(s.do_step(0.0, H), abi::OK);
}

/// A sensor or amplifier parameter out of its range (a gain <= 0 or absurdly large, a Hall
/// offset beyond 1 T, a negative or absurd amplifier lag, NaN) is refused by fmi2SetReal with
/// a message naming the parameter and the value; the start values initialize.
#[test]
fn a_sensor_or_amplifier_parameter_out_of_range_is_refused_naming_it() {
    let l = lib("MaglevPlant");
    for (param, bad) in [
        ("accel_gain", 0.0),
        ("accel_gain", 20.0),
        ("hall_gain", -1.0),
        ("hall_gain", f64::NAN),
        ("hall_offset", 2.0),
        ("gap_sensor_gain", 0.0),
        ("amp_tau", -1e-3),
        ("amp_tau", 1.0),
    ] {
        let s = Slave::new(l, &format!("range-{param}-{bad}"), false).unwrap();
        errors_of(&name(&s));
        assert!(s.set(param, bad).is_err(), "{param} = {bad} accepted");
        let msgs = errors_of(&name(&s));
        assert!(
            msgs.iter().any(|m| m.contains(&format!("'{param}'")) && m.contains(&bad.to_string())),
            "no error message naming '{param}' and {bad}: {msgs:?}"
        );
    }
    let s = Slave::new(l, "range-defaults", false).unwrap();
    for (param, ok) in [("accel_gain", 1.02), ("hall_gain", 0.98), ("hall_offset", -2e-3), ("gap_sensor_gain", 1.01), ("amp_tau", 2e-4)] {
        s.set(param, ok).unwrap();
    }
    s.initialize(0.0).unwrap();
    assert_eq!(s.do_step(0.0, H), abi::OK);
    all_outputs_finite(&s);
}

// ---------------------------------------------------------------------------------------------
// Two versions of the plant in one process; the same FMU 100 times
// ---------------------------------------------------------------------------------------------

/// A second version of MaglevPlant, built for this test: the cdylib compiled with the feature
/// `interface-variant` (build.rs appends modelDescription/variants/MaglevPlant.toml, one
/// extra parameter, so another GUID) into `target/variant`, packaged with the
/// modelDescription.xml that this test generates itself from the same two tables (if the
/// binary's GUID and the XML's disagreed, fmi2Instantiate would refuse).
fn variant_plant() -> PathBuf {
    static P: OnceLock<PathBuf> = OnceLock::new();
    P.get_or_init(|| {
        let root = maglev_cli::package::workspace_root();
        let target = maglev_cli::package::target_dir().join("variant");
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let st = std::process::Command::new(cargo)
            .current_dir(&root)
            .args(["build", "--release", "--quiet", "-p", "maglev_plant", "--features", "maglev-fmu/interface-variant", "--target-dir"])
            .arg(&target)
            .status()
            .expect("cargo");
        assert!(st.success(), "building the variant plant failed");
        let extra = std::fs::read_to_string(root.join("modelDescription/variants/MaglevPlant.toml")).unwrap();
        let toml = format!("{}\n{extra}", maglev_fmu::models::maglev_plant::INTERFACE_TOML);
        let iface = fmi2_interface::Interface::from_toml(&toml).unwrap();
        let xml = iface.model_description_xml(&BTreeMap::new()).unwrap();
        let spec = maglev_fmu::models::FmuSpec {
            model_identifier: "MaglevPlant",
            crate_name: "maglev_plant",
            interface_toml: Box::leak(toml.into_boxed_str()),
            model_description_xml: Box::leak(xml.into_boxed_str()),
        };
        let out = target.join("fmu/MaglevPlant.fmu");
        maglev_cli::package::write_fmu(&spec, &target.join("release/libmaglev_plant.so"), &out, &BTreeMap::new()).unwrap();
        out
    })
    .clone()
}

fn gap_trajectory(s: &Slave, steps: usize) -> Vec<u64> {
    s.initialize(0.0).unwrap();
    let mut out = Vec::with_capacity(steps);
    let mut t = 0.0;
    for k in 0..steps {
        s.set("u", 4.0 + (k as f64 * 1e-3).sin()).unwrap();
        assert_eq!(s.do_step(t, H), abi::OK);
        t += H;
        out.push(s.real("gap").unwrap().to_bits());
    }
    out
}

#[test]
fn two_versions_of_the_plant_with_different_guids_work_in_one_process() {
    let v1 = lib("MaglevPlant");
    let v2 = abi::load(&variant_plant()).unwrap();
    assert_eq!(v1.id(), v2.id(), "both are MaglevPlant");
    assert_ne!(v1.md.guid, v2.md.guid, "the variant must have another GUID");
    assert!(v1.md.var("interface_variant").is_none() && v2.md.var("interface_variant").is_some());
    // Each binary accepts only its own GUID.
    let cb = abi::callbacks();
    let n = std::ffi::CString::new("cross-guid").unwrap();
    let wrong = unsafe {
        v2.b.fmi2Instantiate(n.as_ptr(), fmi::fmi2::binding::fmi2Type_fmi2CoSimulation, v1.guid.as_ptr(), std::ptr::null(), &*cb, 0, 0)
    };
    assert!(wrong.is_null(), "the variant binary accepted the GUID of the other version");
    let probe = Slave::new(&v2, "version-2-probe", false).unwrap();
    probe.initialize(0.0).unwrap();
    assert_eq!(probe.integer("interface_variant").unwrap(), 2, "the variant binary does not know its extra parameter");
    let a = Slave::new(v1, "version-1", false).unwrap();
    let b = Slave::new(&v2, "version-2b", false).unwrap();
    // Interleaved in one process, the same physics: bit-identical trajectories.
    let ta = gap_trajectory(&a, 3000);
    let tb = gap_trajectory(&b, 3000);
    assert_eq!(ta, tb, "the two versions differ in physics");
    // An instance of one version is not an instance of the other (GUID check at the ABI).
    assert_eq!(unsafe { v2.b.fmi2DoStep(a.c, 3000.0 * H, H, 1) }, abi::ERROR);
    // Neither takes the other's serialized FMU state.
    let mut st = std::ptr::null_mut();
    assert_eq!(unsafe { v1.b.fmi2GetFMUstate(a.c, &mut st) }, abi::OK);
    let mut size = 0;
    assert_eq!(unsafe { v1.b.fmi2SerializedFMUstateSize(a.c, st, &mut size) }, abi::OK);
    let mut buf = vec![0 as std::ffi::c_char; size];
    assert_eq!(unsafe { v1.b.fmi2SerializeFMUstate(a.c, st, buf.as_mut_ptr(), size) }, abi::OK);
    let mut other = std::ptr::null_mut();
    assert_eq!(unsafe { v2.b.fmi2DeSerializeFMUstate(b.c, buf.as_ptr(), size, &mut other) }, abi::ERROR);
    let msgs = errors_of("version-2b");
    assert!(msgs.iter().any(|m| m.contains("another FMU or version")), "{msgs:?}");
    assert_eq!(unsafe { v1.b.fmi2FreeFMUstate(a.c, &mut st) }, abi::OK);
}

#[test]
fn the_same_fmu_loaded_100_times_in_one_process_gives_independent_instances() {
    for l in all_libs() {
        // 100 separate unpackings and dlopens of the same .fmu, one instance each.
        let libs: Vec<Loaded> = (0..100).map(|_| abi::load(&l.path).unwrap()).collect();
        let slaves: Vec<Slave> =
            libs.iter().enumerate().map(|(k, x)| Slave::new(x, &format!("load-{}-{k}", l.id()), false).unwrap()).collect();
        let ins = l.md.select(Ty::Real, Causality::Input);
        let outs = l.md.select(Ty::Real, Causality::Output);
        let first = ins.first().expect("an input");
        let x0 = first.start_f64().unwrap_or(0.0);
        for s in &slaves {
            s.initialize(0.0).unwrap();
        }
        // Different inputs per instance, stepped interleaved.
        let input = |k: usize| x0 + 1e-4 * k as f64 * x0.abs().max(1.0);
        let mut t = 0.0;
        for _ in 0..200 {
            for (k, s) in slaves.iter().enumerate() {
                assert_eq!(s.set_real(&[first.vr], &[input(k)]), abi::OK);
                assert_eq!(s.do_step(t, H), abi::OK);
            }
            t += H;
        }
        // Each equals a run of a single instance with its input.
        for k in [0usize, 37, 99] {
            let r = Slave::new(l, &format!("load-ref-{}-{k}", l.id()), false).unwrap();
            r.initialize(0.0).unwrap();
            let mut t = 0.0;
            for _ in 0..200 {
                r.set_real(&[first.vr], &[input(k)]);
                assert_eq!(r.do_step(t, H), abi::OK);
                t += H;
            }
            for o in &outs {
                assert_eq!(
                    slaves[k].real(&o.name).unwrap().to_bits(),
                    r.real(&o.name).unwrap().to_bits(),
                    "{}: load {k}, output {} differs from a lone instance",
                    l.id(),
                    o.name
                );
            }
        }
        drop(slaves);
        drop(libs);
    }
}
