//! The further tables of some targets: NBA's ablation and choice of ω, TrajNet++'s marginal
//! metrics, the SSWNP study's variants against B.

use super::*;

/// The paper's NBA tables beside ours: the four horizons, the ablation (B, B+SC, B+SC+NP) and
/// the choice of ω on held-out validation scenes.
pub(super) fn nba_tables<R: Registry>(a: &Args<R>, model: &str, md: &mut String) -> Result<()> {
    let split = a.target.splits[0];
    let runs = |v: &str| finished(a, model, split, v);
    let label = |h: f64| format!("{h:.1} s");
    writeln!(md)?;
    writeln!(
        md,
        "## minADE/minFDE@20 at the paper's horizons (test part; mean ± std over seeds)"
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "| horizon | paper B | paper B+SSWNP | our B | our B+SSWNP | seeds B / S |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|")?;
    let (rb, rs) = (runs(B.name), runs(SSWNP.name));
    for (h, p) in paper::nba_main() {
        let (ba, bf) = at_horizon(&rb, &label(h));
        let (sa, sf) = at_horizon(&rs, &label(h));
        writeln!(
            md,
            "| {} | {} / {} | {} / {} | {} | {} | {} / {} |",
            label(h),
            p.baseline.ade,
            p.baseline.fde,
            p.sswnp.ade,
            p.sswnp.fde,
            ade_fde(&ba, &bf),
            ade_fde(&sa, &sf),
            ba.len(),
            sa.len()
        )?;
    }

    writeln!(md)?;
    writeln!(
        md,
        "## Ablation: B, B + spatial consistency (SC), B + SC + noise prediction (NP) (test part)"
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "B+SC trains both views through L_sup without the noise head; B+SC+NP is B+SSWNP. Same ω/λ, schedule and seeds."
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "| variant | horizon | paper ADE / FDE | our ADE / FDE | seeds |"
    )?;
    writeln!(md, "|---|---|---|---|---|")?;
    for (name, pa, pf) in paper::nba_ablation() {
        let ours = runs(if name == "B+SC+NP" { SSWNP.name } else { name });
        for (i, h) in paper::NBA_HORIZONS_S.iter().enumerate() {
            let (oa, of) = at_horizon(&ours, &label(*h));
            writeln!(
                md,
                "| {name} | {} | {} / {} | {} | {} |",
                label(*h),
                pa[i],
                pf[i],
                ade_fde(&oa, &of),
                oa.len()
            )?;
        }
    }

    writeln!(md)?;
    writeln!(
        md,
        "## Choice of ω: minADE/minFDE@20 at 4.0 s on the validation part"
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "The original has no validation set; ours is the held-out block of the training scenes named in the data line. ω = 0 is the plain baseline (as in the paper); ω = 0.05 is B+SSWNP; λ is the paper's. The test part is never used to choose."
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "| ω | paper val ADE / FDE | our val ADE / FDE | seeds | lowest ours |"
    )?;
    writeln!(md, "|---|---|---|---|---|")?;
    let mut rows = Vec::new();
    for (omega, p) in paper::nba_omega() {
        let variant = match omega {
            0.0 => B.name.to_string(),
            w if Some(w) == paper::omega_lambda(a.target.dataset, split).map(|o| o.omega) => {
                SSWNP.name.to_string()
            }
            w => format!("omega{w}"),
        };
        let (va, vf) = over_runs(a, model, split, &variant, |run, seed| {
            valid_eval(a, run, seed).map(|r| Some((r.min_ade, r.min_fde)))
        })?;
        rows.push((omega, p, va, vf));
    }
    let best = rows
        .iter()
        .filter(|r| !r.2.is_empty())
        .min_by(|x, y| mean_std(&x.2).0.total_cmp(&mean_std(&y.2).0))
        .map(|r| r.0);
    for (omega, p, va, vf) in &rows {
        writeln!(
            md,
            "| {omega} | {} / {} | {} | {} | {} |",
            p.ade,
            p.fde,
            ade_fde(va, vf),
            va.len(),
            if Some(*omega) == best { "**←**" } else { "" }
        )?;
    }
    Ok(())
}

/// AutoBot's marginal metrics beside the scene-level ones of the main table: per agent present
/// at the last observed step, best of the 6 modes (`eval --protocol marginal`), test part.
pub(super) fn trajnet_tables<R: Registry>(a: &Args<R>, model: &str, md: &mut String) -> Result<()> {
    writeln!(md)?;
    writeln!(
        md,
        "## Marginal minADE/minFDE@6 (per agent, test part; the paper reports scene-level only)"
    )?;
    writeln!(md)?;
    writeln!(md, "| split | our B | our B+SSWNP | seeds B / S |")?;
    writeln!(md, "|---|---|---|---|")?;
    for split in a.target.splits {
        let marginal = |v: &str| {
            over_runs(a, model, split, v, |run, seed| {
                cached_eval(
                    a,
                    run,
                    seed,
                    "test",
                    Some("marginal"),
                    "test-marginal-eval.json",
                )
                .map(|r| Some((r.min_ade, r.min_fde)))
            })
        };
        let (ba, bf) = marginal(B.name)?;
        let (sa, sf) = marginal(SSWNP.name)?;
        writeln!(
            md,
            "| {split} | {} | {} | {} / {} |",
            ade_fde(&ba, &bf),
            ade_fde(&sa, &sf),
            ba.len(),
            sa.len()
        )?;
    }
    Ok(())
}

/// The test-noise level of the study's noisy column (metres, added to the observed past):
/// one level for every split, large enough to show on eth's ω = 0.01 as on zara1's 0.1.
pub(super) const STUDY_TEST_NOISE: f64 = 0.1;

/// The study's tables for one model: per split, every variant against B on the same seeds
/// (clean and noisy test, best epochs), under the run's own selection rule and the other.
pub(super) fn study_tables<R: Registry>(a: &Args<R>, model: &str, md: &mut String) -> Result<()> {
    let t = a.target;
    writeln!(md)?;
    writeln!(
        md,
        "## The controlled study: every variant against B, seed by seed"
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "Variants: B; B-lr2x (B at twice the learning rate: the step-size control); B+SSWNP (the paper's recipe, views summed: \"S Sum\"); S-Mean (views averaged: B's step under SGD); S-Mean-CleanLast (averaged, the last observed point left un-noised); B+SC-Mean (consistency alone, averaged, no noise head). Paired V − B: per-seed differences on the seeds both finished, mean ± std, negative = V better. Noisy test: {STUDY_TEST_NOISE} m Gaussian noise on the observed past (the same draws for every variant of a seed). A recipe is chosen on the validation column (mean over seeds), never on the test columns. Head L_ss / ω²: the training L_ss at the selected epoch over what a head that always outputs zero scores (ω²); below 1 the head predicts some of the noise."
    )?;
    for split in t.splits {
        let rows: Vec<(&str, Vec<Finished>)> = variants(t)
            .iter()
            .map(|v| (v.name, finished(a, model, split, v.name)))
            .filter(|(_, f)| !f.is_empty())
            .collect();
        if rows.is_empty() {
            continue;
        }
        let base = rows
            .iter()
            .find(|(n, _)| *n == "B")
            .map(|(_, f)| f.clone())
            .unwrap_or_default();
        for sel in [Selection::ValidMinAde, Selection::ValidLoss] {
            if rows.iter().all(|(_, runs)| {
                runs.iter()
                    .all(|f| f.summary.test_under(Some(sel)).is_none())
            }) {
                continue;
            }
            writeln!(md)?;
            writeln!(
                md,
                "### {split}: selected on the {}",
                selection_words(sel, 20)
            )?;
            writeln!(md)?;
            writeln!(
                md,
                "| variant | seeds | valid {} at the best epoch | test ADE / FDE | ADE per seed | paired V − B ADE | paired V − B FDE | noisy ADE / FDE | paired noisy V − B ADE | head L_ss / ω² | best epochs | epochs run |",
                match sel {
                    Selection::ValidLoss => "loss".to_string(),
                    Selection::ValidMinAde => "minADE@20".to_string(),
                }
            )?;
            writeln!(md, "|{}", "---|".repeat(12))?;
            let b = study_values(a, &base, sel)?;
            for (name, runs) in &rows {
                let v = study_values(a, runs, sel)?;
                let (pa, pf) = study_paired(&b.clean, &v.clean);
                let (pn, _) = study_paired(&b.noisy, &v.noisy);
                // B's own row has no difference to B; a column without values reads "–".
                let against_b = |d: &[f64]| {
                    if *name == "B" {
                        "–".to_string()
                    } else {
                        fmt_diff(d)
                    }
                };
                let ms_or_dash = |v: &[f64]| {
                    if v.is_empty() {
                        "–".to_string()
                    } else {
                        fmt_ms(v)
                    }
                };
                let col = |x: &[(u64, f64, f64)], i: usize| -> Vec<f64> {
                    x.iter().map(|r| if i == 0 { r.1 } else { r.2 }).collect()
                };
                writeln!(
                    md,
                    "| {name} | {} | {} | {} / {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    v.clean.len(),
                    ms_or_dash(&v.valid),
                    fmt_ms(&col(&v.clean, 0)),
                    fmt_ms(&col(&v.clean, 1)),
                    v.clean
                        .iter()
                        .map(|r| format!("{:.3}", r.1))
                        .collect::<Vec<_>>()
                        .join(", "),
                    against_b(&pa),
                    against_b(&pf),
                    if v.noisy.is_empty() {
                        "–".to_string()
                    } else {
                        format!(
                            "{} / {}",
                            fmt_ms(&col(&v.noisy, 0)),
                            fmt_ms(&col(&v.noisy, 1))
                        )
                    },
                    against_b(&pn),
                    ms_or_dash(&v.head),
                    v.best
                        .iter()
                        .map(|e| e.to_string())
                        .collect::<Vec<_>>()
                        .join(","),
                    v.last
                        .iter()
                        .map(|e| e.to_string())
                        .collect::<Vec<_>>()
                        .join(","),
                )?;
            }
        }
    }
    Ok(())
}

/// Per seed: (seed, ADE, FDE) on the clean and on the noisy test, best and last epochs.
#[derive(Default)]
pub(super) struct StudyValues {
    pub(super) clean: Vec<(u64, f64, f64)>,
    pub(super) noisy: Vec<(u64, f64, f64)>,
    pub(super) best: Vec<usize>,
    pub(super) last: Vec<usize>,
    /// The selection metric at each seed's selected epoch (what a recipe is chosen on).
    pub(super) valid: Vec<f64>,
    /// [`head_skill`] at each seed's selected epoch (runs with a noise head).
    pub(super) head: Vec<f64>,
}

/// How well the noise head predicts `Φ`: the training `L_ss` of `epoch` over `ω²`, what a head
/// that always outputs zero scores (`MSE(0, 0) + MSE(0, Φ)`, `Φ ~ N(0, ω²)`). Below 1 the head
/// has learnt something about the noise; at or above 1 it has not. `None` without a head.
pub(super) fn head_skill<R: Registry>(run: &Path, epoch: usize) -> Option<f64> {
    let exp = crate::experiment::load::<R>(&run.join("config.ron")).ok()?;
    let s = exp.sswnp.filter(|s| s.noise_prediction)?;
    let omega = s.omega.filter(|w| *w > 0.0)?;
    let ss = sswnp::train::read_curves(run)
        .into_iter()
        .find(|c| c.split == "train" && c.metric == "L_ss")?;
    let at = ss.points.iter().find(|p| p.epoch == epoch)?;
    Some(at.value / (omega * omega))
}

pub(super) fn study_values<R: Registry>(
    a: &Args<R>,
    runs: &[Finished],
    sel: Selection,
) -> Result<StudyValues> {
    let mut v = StudyValues::default();
    for f in runs {
        let (Some(fit), Some(test), Some(best)) = (
            &f.summary.fit,
            f.summary.test_under(Some(sel)),
            f.summary.best_epoch_under(Some(sel)),
        ) else {
            continue;
        };
        v.clean.push((f.seed, test.min_ade, test.min_fde));
        v.best.push(best);
        v.last.push(fit.last_epoch);
        v.valid.extend(
            fit.best_by
                .iter()
                .find(|b| b.selection == sel)
                .map(|b| b.value),
        );
        if let Some(r) = head_skill::<R>(&f.dir, best) {
            v.head.push(r);
        }
        let file = format!("test-noise{STUDY_TEST_NOISE}-{}-eval.json", sel.label());
        if f.dir.join(sel.file_name()).exists() || f.dir.join(&file).exists() {
            let r = cached_eval_selected(a, &f.dir, f.seed, sel, STUDY_TEST_NOISE, &file)?;
            v.noisy.push((f.seed, r.min_ade, r.min_fde));
        }
    }
    Ok(v)
}

/// Per-seed differences `V − B` (ADE, FDE) over the seeds both have.
pub(super) fn study_paired(b: &[(u64, f64, f64)], v: &[(u64, f64, f64)]) -> (Vec<f64>, Vec<f64>) {
    v.iter()
        .filter_map(|(seed, ade, fde)| {
            b.iter()
                .find(|r| r.0 == *seed)
                .map(|r| (ade - r.1, fde - r.2))
        })
        .unzip()
}

/// The test evaluation of the model a run keeps under `sel`, at `test_noise`, kept in `file`
/// in the run directory (evaluated again when older than those weights).
pub(super) fn cached_eval_selected<R: Registry>(
    a: &Args<R>,
    run: &Path,
    seed: u64,
    sel: Selection,
    test_noise: f64,
    file: &str,
) -> Result<crate::report::EvalJson> {
    let source = crate::run::EvalSource::RunSelected {
        dir: run.to_path_buf(),
        selection: sel,
    };
    let req = crate::registry::EvalRequest {
        seed,
        ..Default::default()
    };
    let weights = run.join(sel.file_name());
    cached_eval_of(
        a,
        source,
        &weights,
        "test",
        req,
        test_noise,
        &run.join(file),
    )
}
