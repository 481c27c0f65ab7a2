//! `ramm export int8`: calibrate, quantise, check and write the int8 student.

use crate::export::Int8Args;
use anyhow::{Context, Result, bail};
use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::obs::{Role, Task};
use ramm_core::policy::Tap;
use ramm_core::weights::{Blob, Manifest, Provenance, Quantisation};
use ramm_host::blob_file::AlignedBlob;
use ramm_host::policy_file::PolicyFile;
use ramm_host::quantize::{self, Recording};
use std::fmt::Write as _;
use std::time::Instant;

pub fn main(a: &Int8Args) -> Result<()> {
    let path = &a.weights;
    let policy = PolicyFile::load("f32", path)?;
    let spec = policy.spec;
    if (spec.task, spec.role) != (Task::Navigation, Role::Student) {
        bail!("export int8 quantises navigation students; {} is not one", spec.name());
    }
    let f32_manifest = policy.manifest();
    let name = format!("{}-int8", spec.name());
    let (bp, jp, rp) = (
        a.output.out.join(format!("{name}.rmw")),
        a.output.out.join(format!("{name}.json")),
        a.output.out.join(format!("{name}-report.json")),
    );
    ramm_host::atomic::refuse_existing(&[&bp, &jp, &rp], a.output.force)?;
    let blob = policy.blob();
    // The calibration episodes are driven by the shipped student unless this is that student.
    let own = spec.name() == NAV_STUDENT_CPU.name();
    let driver =
        Blob::parse(if own { policy.blob_bytes() } else { ramm_weights::NAV_STUDENT_CPU })?;
    let range = f32_manifest.risk.beta_range();
    let calib = Recording::top_level(a.calibration_seed, a.episodes, range);
    let check = Recording::top_level(a.calibration_seed + 1, a.check_episodes, range);
    let level = calib.level;

    let t0 = Instant::now();
    let ranges = quantize::calibrate(spec, &blob, &driver, &calib)?;
    println!(
        "calibrated on {} episodes ({} frames, seed {}) in {:.1} s",
        a.episodes,
        ranges.frames,
        a.calibration_seed,
        t0.elapsed().as_secs_f64()
    );
    let bytes = quantize::quantize(spec, &blob, &ranges)?;
    let qblob_store = AlignedBlob::new(&bytes);
    let qblob = Blob::parse(qblob_store.bytes())?;
    let t1 = Instant::now();
    let errors = quantize::compare(spec, &blob, &qblob, &driver, &check)?;
    println!(
        "compared on {} episodes ({} steps, seed {}) in {:.1} s",
        a.check_episodes,
        errors.steps,
        check.seed,
        t1.elapsed().as_secs_f64()
    );

    // Manifest: the f32 one's risk, normaliser and provenance, with the quantisation.
    let q = quantize::activation_qparams(spec, &ranges);
    let source = path.display().to_string();
    let calibration = format!(
        "{} navigation episodes on the deployment path driven by {}, seed {}, level {level}, beta {}..{}",
        a.episodes,
        if spec.name() == NAV_STUDENT_CPU.name() {
            "itself"
        } else {
            "the shipped nav-student-cpu"
        },
        a.calibration_seed,
        range.0,
        range.1
    );
    let commit = crate::git_commit();
    let p = &f32_manifest.provenance;
    let provenance = Provenance { commit: &commit, ..*p };
    let mut m =
        Manifest::new(spec, &qblob, f32_manifest.risk, f32_manifest.normaliser, provenance)?;
    m.quantisation = Some(Quantisation {
        source: &source,
        calibration: &calibration,
        frames: ranges.frames,
        scale: q.map(|(s, _)| s),
        zero_point: q.map(|(_, z)| z),
    });
    m.check(&qblob, spec).context("int8 manifest")?;
    let mut json = vec![0u8; 8192];
    let n = m.write(&mut json)?;
    json.truncate(n);
    json.push(b'\n');

    std::fs::create_dir_all(&a.output.out)?;
    ramm_host::atomic::write_pair(&bp, &bytes, &jp, &json)?;

    // Report.
    let mut table = String::new();
    let mut taps = Vec::new();
    writeln!(
        table,
        "{:<12} {:>10} {:>5} {:>9} {:>9}",
        "activation", "scale", "zp", "max LSB", "mean LSB"
    )?;
    for t in Tap::all(spec.encoder.n_conv) {
        let i = t.id();
        let (s, z) = q[i];
        writeln!(
            table,
            "{:<12} {:>10.3e} {:>5} {:>9} {:>9.3}",
            format!("{t:?}"),
            s,
            z,
            errors.lsb_max[i],
            errors.lsb_mean(t)
        )?;
        taps.push(serde_json::json!({
            "tap": format!("{t:?}"), "scale": s, "zero_point": z,
            "range": [ranges.lo[i], ranges.hi[i]],
            "lsb_max": errors.lsb_max[i], "lsb_mean": errors.lsb_mean(t),
        }));
    }
    let actions: Vec<_> = (0..spec.actions)
        .map(|k| {
            serde_json::json!({
                "max_abs_error": errors.action_max[k], "mean_abs_error": errors.action_mean(k),
                "max_abs_f32": errors.action_abs[k],
            })
        })
        .collect();
    writeln!(table, "action errors (max / mean |int8 − f32|, largest |f32|):")?;
    for k in 0..spec.actions {
        writeln!(
            table,
            "  a{k}: {:.4} / {:.5}   ({:.3})",
            errors.action_max[k],
            errors.action_mean(k),
            errors.action_abs[k]
        )?;
    }
    print!("{table}");
    let report = serde_json::json!({
        "source": source, "int8": bp.display().to_string(),
        "f32_bytes": policy.blob_bytes().len(), "int8_bytes": bytes.len(),
        "calibration": {"episodes": a.episodes, "seed": a.calibration_seed, "frames": ranges.frames,
                        "cell_max_abs": ranges.cell,
                        "cell_frac": quantize::cell_frac(ranges.cell)},
        "check": {"episodes": a.check_episodes, "seed": check.seed, "steps": errors.steps},
        "activations": taps, "actions": actions,
    });
    ramm_host::atomic::write(&rp, serde_json::to_string_pretty(&report)? + "\n")?;
    println!(
        "wrote {} ({} bytes, f32 {} bytes), {} and {}",
        bp.display(),
        bytes.len(),
        policy.blob_bytes().len(),
        jp.display(),
        rp.display()
    );
    Ok(())
}
