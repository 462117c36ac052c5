//! MI-Σ-GIRL: recovery of known intentions on synthetic experts, EM against the exact search,
//! branch and bound against brute force, determinism, input errors, and the reference data
//! (gridworld known groups; highway against the published clustering).

mod common;

use common::l1;
use regimewatch::base::rng;
use regimewatch::cluster::{
    self, exact, ClusterSettings, EmSettings, ExactSettings, Expert, GroupCache, Likelihood, Search,
};
use regimewatch::data::jacobians::load_jacobians;
use regimewatch::girl::{CovarianceKind, SimplexSettings};
use regimewatch::gradient::Jacobians;
use regimewatch::testkit::reference_or_skip;

/// Per-episode Jacobians Ĵ_e = M + E_e with M = R (I − ωωᵀ/‖ω‖²) (so Mω = 0: ω is the intention)
/// for a random R (each expert its own policy), and Gaussian noise E_e of scale `noise`.
fn synthetic_jacobians(omega: &[f64], n: usize, d: usize, noise: f64, seed: u64) -> Jacobians {
    let q = omega.len();
    let mut rs = rng::seeded(seed);
    let mut gauss = || {
        // Box–Muller on u ∈ [1e-300, 1): this test's own variant, kept so that its synthetic
        // experts stay bit for bit what they were.
        let u: f64 = rng::uniform(&mut rs).max(1e-300);
        let v: f64 = rng::uniform(&mut rs);
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    };
    let r: Vec<f64> = (0..d * q).map(|_| gauss()).collect();
    let nn: f64 = omega.iter().map(|x| x * x).sum();
    let mut mean = vec![0.0; d * q];
    for u in 0..d {
        for v in 0..q {
            let mut s = 0.0;
            for l in 0..q {
                let p = if l == v { 1.0 } else { 0.0 } - omega[l] * omega[v] / nn;
                s += r[u * q + l] * p;
            }
            mean[u * q + v] = s;
        }
    }
    let mut data = Vec::with_capacity(n * d * q);
    for _ in 0..n {
        for x in &mean {
            data.push(x + noise * gauss());
        }
    }
    Jacobians::new("synthetic", n, d, q, data).unwrap()
}

const INTENTIONS: [[f64; 3]; 3] = [[0.7, 0.2, 0.1], [0.1, 0.3, 0.6], [0.25, 0.65, 0.1]];

fn synthetic_experts(per: usize, kinds: usize, noise: f64, seed: u64) -> (Vec<Expert>, Vec<usize>) {
    let mut experts = Vec::new();
    let mut truth = Vec::new();
    for e in 0..per * kinds {
        let j = e % kinds;
        let jac = synthetic_jacobians(&INTENTIONS[j], 40, 6, noise, seed * 1000 + e as u64);
        let name = format!("e{e}");
        experts.push(
            Expert::from_jacobians(
                &name,
                &jac,
                CovarianceKind::LedoitWolf,
                &SimplexSettings::default(),
            )
            .unwrap(),
        );
        truth.push(j);
    }
    (experts, truth)
}

/// Whether two labelings are the same partition.
fn same_partition(a: &[usize], b: &[usize]) -> bool {
    exact::canonical(a) == exact::canonical(b)
}

#[test]
fn em_recovers_three_known_intentions_and_their_weights() {
    let (experts, truth) = synthetic_experts(3, 3, 0.05, 1);
    for (likelihood, hard) in [
        (Likelihood::Eq11, false),
        (Likelihood::Eq11, true),
        (Likelihood::Authors, false),
        (Likelihood::Authors, true),
    ] {
        let settings = ClusterSettings {
            em: EmSettings {
                restarts: 20,
                likelihood,
                hard,
                ..EmSettings::default()
            },
            search: Search::Em,
            ..ClusterSettings::default()
        };
        let c = cluster::cluster(&experts, 3, &settings).unwrap();
        assert!(
            same_partition(&c.labels, &truth),
            "{likelihood:?} hard={hard}: {:?} vs {truth:?}",
            c.labels
        );
        for (i, &l) in c.labels.iter().enumerate() {
            let err = l1(&c.clusters[l].weights, &INTENTIONS[truth[i]]);
            assert!(
                err < 0.05,
                "{likelihood:?} hard={hard}: cluster {l} weights {:?} vs {:?} (L1 {err})",
                c.clusters[l].weights,
                INTENTIONS[truth[i]]
            );
        }
    }
}

#[test]
fn em_recovers_two_intentions_with_unequal_group_sizes() {
    // Five experts of intention 0, two of intention 1.
    let mut experts = Vec::new();
    let mut truth = Vec::new();
    for e in 0..7 {
        let j = usize::from(e >= 5);
        let jac = synthetic_jacobians(&INTENTIONS[j], 30, 5, 0.05, 77 + e as u64);
        experts.push(
            Expert::from_jacobians(
                &format!("x{e}"),
                &jac,
                CovarianceKind::LedoitWolf,
                &SimplexSettings::default(),
            )
            .unwrap(),
        );
        truth.push(j);
    }
    let em = ClusterSettings {
        search: Search::Em,
        ..ClusterSettings::default()
    };
    let c = cluster::cluster(&experts, 2, &em).unwrap();
    assert!(same_partition(&c.labels, &truth), "{:?}", c.labels);
    for (i, &l) in c.labels.iter().enumerate() {
        assert!(l1(&c.clusters[l].weights, &INTENTIONS[truth[i]]) < 0.05);
    }
}

/// Brute force over every labeling in 0..k^m, keeping those that use all k groups.
fn brute_force(experts: &[Expert], k: usize, cache: &mut GroupCache) -> f64 {
    let m = experts.len();
    let simplex = SimplexSettings::default();
    let mut best = f64::INFINITY;
    let total = k.pow(m as u32);
    for code in 0..total {
        let mut labels = vec![0; m];
        let mut c = code;
        for l in labels.iter_mut() {
            *l = c % k;
            c /= k;
        }
        if (0..k).any(|j| !labels.contains(&j)) {
            continue;
        }
        let (loss, _) = cluster::loss::partition_loss(experts, &labels, k, &simplex, cache);
        best = best.min(loss);
    }
    best
}

#[test]
fn exact_search_with_and_without_pruning_equals_brute_force() {
    // Noisy, overlapping intentions so that the partition landscape is not trivial.
    let (experts, _) = synthetic_experts(2, 3, 0.6, 5);
    let simplex = SimplexSettings::default();
    for k in 1..=4 {
        let mut cache = GroupCache::new();
        let brute = brute_force(&experts, k, &mut cache);
        let pruned = exact::exact(
            &experts,
            k,
            &simplex,
            &ExactSettings::default(),
            &mut cache,
            None,
        )
        .unwrap();
        let full = exact::exact(
            &experts,
            k,
            &simplex,
            &ExactSettings {
                prune: false,
                ..ExactSettings::default()
            },
            &mut cache,
            None,
        )
        .unwrap();
        assert_eq!(full.partitions_evaluated as u128, exact::stirling2(6, k));
        assert!((pruned.total_loss - brute).abs() <= 1e-9 * brute.abs().max(1.0));
        assert!((full.total_loss - brute).abs() <= 1e-9 * brute.abs().max(1.0));
        assert!(
            same_partition(&pruned.labels, &full.labels) || pruned.total_loss == full.total_loss
        );
    }
}

#[test]
fn em_with_restarts_reaches_the_exact_minimum_on_small_instances() {
    for seed in 0..4 {
        let (experts, _) = synthetic_experts(2, 3, 0.4, 10 + seed);
        for k in 2..=3 {
            let mut cache = GroupCache::new();
            let ex = exact::exact(
                &experts,
                k,
                &SimplexSettings::default(),
                &ExactSettings::default(),
                &mut cache,
                None,
            )
            .unwrap();
            for hard in [false, true] {
                let settings = ClusterSettings {
                    em: EmSettings {
                        restarts: 30,
                        likelihood: Likelihood::Authors,
                        hard,
                        seed,
                        ..EmSettings::default()
                    },
                    search: Search::Em,
                    ..ClusterSettings::default()
                };
                let c = cluster::cluster_with_cache(&experts, k, &settings, &mut cache).unwrap();
                assert!(
                    c.total_loss <= ex.total_loss * (1.0 + 1e-9),
                    "seed {seed} k {k} hard {hard}: EM {} > exact {}",
                    c.total_loss,
                    ex.total_loss
                );
                // And the exact search can never be beaten.
                assert!(ex.total_loss <= c.total_loss * (1.0 + 1e-9));
            }
        }
    }
}

#[test]
fn exact_method_is_never_worse_than_em_and_reports_its_search() {
    let (experts, _) = synthetic_experts(2, 3, 0.5, 99);
    let settings = ClusterSettings {
        search: Search::Exact,
        em: EmSettings {
            restarts: 5,
            ..EmSettings::default()
        },
        ..ClusterSettings::default()
    };
    let c = cluster::cluster(&experts, 3, &settings).unwrap();
    let x = c.exact.as_ref().unwrap();
    assert_eq!(x.partitions, 90);
    assert!(c.total_loss <= c.em.partition_loss * (1.0 + 1e-12));
    assert!((c.total_loss - x.total_loss).abs() <= 1e-9 * c.total_loss);
}

#[test]
fn same_seed_gives_bit_identical_results() {
    let (experts, _) = synthetic_experts(2, 3, 0.3, 3);
    let settings = ClusterSettings {
        em: EmSettings {
            restarts: 10,
            init: cluster::Init::RandomAssignment,
            seed: 42,
            ..EmSettings::default()
        },
        ..ClusterSettings::default()
    };
    let a = cluster::cluster(&experts, 3, &settings).unwrap();
    let b = cluster::cluster(&experts, 3, &settings).unwrap();
    assert_eq!(
        serde_json::to_string(&a).unwrap(),
        serde_json::to_string(&b).unwrap()
    );
}

#[test]
fn parallel_restarts_equal_one_thread_exactly() {
    // Soft restarts run on several threads; the clustering (and every restart's score) must be
    // the one `threads = 1` gives, bit for bit, whatever the thread count. Fresh experts for
    // each run, so that no run is answered from another's evaluation memo.
    let mut joins = 0;
    for (init, likelihood) in [
        (cluster::Init::Mixed, cluster::Likelihood::Eq11),
        (cluster::Init::RandomAssignment, cluster::Likelihood::Eq11),
        (cluster::Init::Mixed, cluster::Likelihood::Authors),
    ] {
        let run = |threads: usize| {
            let (experts, _) = synthetic_experts(3, 3, 0.3, 5);
            let settings = ClusterSettings {
                em: EmSettings {
                    restarts: 24,
                    init,
                    likelihood,
                    seed: 7,
                    threads,
                    ..EmSettings::default()
                },
                ..ClusterSettings::default()
            };
            let c = cluster::cluster(&experts, 3, &settings).unwrap();
            (serde_json::to_string(&c).unwrap(), c.em.joined_restarts)
        };
        let (serial, joined) = run(1);
        joins += joined;
        // 5 and 8 threads exceed JOIN_LAG: workers wait for the restarts they may join.
        for threads in [0, 2, 3, 5, 8] {
            assert_eq!(
                run(threads).0,
                serial,
                "{init:?} {likelihood:?}, {threads} threads"
            );
        }
    }
    // The comparison covers restarts that joined an earlier one's end point.
    assert!(
        joins > 0,
        "no restart joined: the test does not cover joining"
    );
}

#[test]
fn loss_curve_is_nonincreasing_in_k() {
    let (experts, _) = synthetic_experts(2, 3, 0.3, 8);
    let settings = ClusterSettings {
        search: Search::Exact,
        em: EmSettings {
            restarts: 5,
            hard: true,
            ..EmSettings::default()
        },
        ..ClusterSettings::default()
    };
    let curve = cluster::loss_curve(&experts, 6, &settings, &mut GroupCache::new()).unwrap();
    assert_eq!(curve.len(), 6);
    for w in curve.windows(2) {
        assert!(
            w[1].total_loss <= w[0].total_loss * (1.0 + 1e-9),
            "{curve:?}"
        );
    }
    // k = m: every expert alone, the sum of the individual losses.
    let own: f64 = experts.iter().map(|e| e.individual_loss).sum();
    assert!((curve[5].total_loss - own).abs() <= 1e-9 * own);
}

#[test]
fn invalid_inputs_are_clear_errors() {
    let (mut experts, _) = synthetic_experts(1, 3, 0.1, 4);
    let s = ClusterSettings::default();
    for k in [4, 0] {
        let e = cluster::cluster(&experts, k, &s).unwrap_err();
        assert!(
            matches!(&e, regimewatch::Error::Setting { name, value, .. }
                if name == "clusters" && *value == k.to_string()),
            "{e:?}"
        );
        assert!(
            e.to_string().contains("1 ≤ k ≤ 3 (the number of experts)"),
            "{e}"
        );
    }
    let e = cluster::cluster(&[], 1, &s).unwrap_err().to_string();
    assert!(e.contains("no experts"), "{e}");
    let two = synthetic_jacobians(&[0.5, 0.5], 20, 4, 0.1, 1);
    experts.push(
        Expert::from_jacobians(
            "two",
            &two,
            CovarianceKind::LedoitWolf,
            &SimplexSettings::default(),
        )
        .unwrap(),
    );
    let e = cluster::cluster(&experts, 2, &s).unwrap_err().to_string();
    assert!(e.contains("`two` has 2 reward features"), "{e}");
    experts.pop();
    experts[1].name = "e0".into();
    let e = cluster::cluster(&experts, 2, &s).unwrap_err().to_string();
    assert!(e.contains("`e0` given twice"), "{e}");
}

fn run_cli(args: &[&str]) -> (bool, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_regimewatch"))
        .arg("cluster")
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn command_rejects_bad_arguments_with_messages() {
    let dir = std::env::temp_dir().join(format!("rw-cluster-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut paths = Vec::new();
    for (i, w) in INTENTIONS.iter().enumerate() {
        let jac = synthetic_jacobians(w, 20, 4, 0.05, 50 + i as u64);
        let p = dir.join(format!("j{i}.npy"));
        regimewatch::data::npy::write_f64(&p, &[20, 4, 3], jac.as_slice()).unwrap();
        paths.push(p.display().to_string());
    }
    let a = format!("a={}", paths[0]);
    let b = format!("b={}", paths[1]);
    let c = format!("c={}", paths[2]);
    let (ok, _, err) = run_cli(&["--jacobians", "-k", "2", "--expert", &a, "--expert", &a]);
    assert!(!ok && err.contains("`a` is given twice"), "{err}");
    let (ok, _, err) = run_cli(&["--jacobians", "-k", "3", "--expert", &a, "--expert", &b]);
    assert!(!ok && err.contains("expected 1 ≤ k ≤ 2"), "{err}");
    let missing = format!("m={}", dir.join("nope.npy").display());
    let (ok, _, err) = run_cli(&["--jacobians", "-k", "1", "--expert", &missing]);
    assert!(!ok && err.contains("nope.npy"), "{err}");
    let (ok, _, err) = run_cli(&["--jacobians", "-k", "1", "--expert", "noequals"]);
    assert!(!ok && err.contains("expected NAME=PATH"), "{err}");
    // A good run prints the JSON object with the documented fields.
    let (ok, out, err) = run_cli(&[
        "--jacobians",
        "-k",
        "3",
        "--restarts",
        "5",
        "--search",
        "exact",
        "--json",
        "--expert",
        &a,
        "--expert",
        &b,
        "--expert",
        &c,
    ]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["k"], 3);
    assert_eq!(v["restarts"], 5);
    assert_eq!(v["assignment"].as_object().unwrap().len(), 3);
    assert_eq!(v["clusters"].as_array().unwrap().len(), 3);
    assert!(v["total_loss"].as_f64().unwrap() >= 0.0);
    for cl in v["clusters"].as_array().unwrap() {
        assert_eq!(cl["members"].as_array().unwrap().len(), 1);
        assert_eq!(cl["weights"].as_array().unwrap().len(), 3);
    }
    std::fs::remove_dir_all(&dir).ok();
}

fn gridworld_expert(root: &std::path::Path, intention: &str, index: usize, n: usize) -> Expert {
    let jac =
        load_jacobians(&root.join(format!("gridworld/{intention}/dataset_{index}.npy"))).unwrap();
    let (d, q) = (jac.n_params(), jac.n_features());
    let jac = Jacobians::new(intention, n, d, q, jac.as_slice()[..n * d * q].to_vec()).unwrap();
    let (jac, _) = jac.filter_zero_params(1e-8).unwrap();
    Expert::from_jacobians(
        intention,
        &jac,
        CovarianceKind::LedoitWolf,
        &SimplexSettings::default(),
    )
    .unwrap()
}

/// The authors' score of a soft 2×3 assignment of (center, up, border):
/// max(Σ P⊙P_true, Σ P⊙P_true[::−1]) with P_true = [[1,0,0],[0,1,1]]; 3 = perfect.
fn gridworld_score(z: &[Vec<f64>]) -> f64 {
    let truth = [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]];
    let score = |flip: bool| -> f64 {
        (0..2)
            .map(|j| {
                let t = if flip { truth[1 - j] } else { truth[j] };
                (0..3).map(|i| z[i][j] * t[i]).sum::<f64>()
            })
            .sum()
    };
    score(false).max(score(true))
}

#[test]
fn gridworld_known_intention_groups_are_recovered() {
    let Some(root) = reference_or_skip("gridworld") else {
        return;
    };
    // The authors' column means and their number of runs scoring ≈ 3 (reference README).
    let published_means = [2.7656, 2.7327, 2.6188, 2.8618, 2.7336];
    let published_perfect = [15, 14, 13, 16, 15];
    for (col, n) in [5usize, 10, 20, 30, 100].into_iter().enumerate() {
        let mut total = [0.0; 2];
        let mut perfect = [0; 2];
        for index in 0..20 {
            let experts: Vec<Expert> = ["center", "up", "border"]
                .iter()
                .map(|w| gridworld_expert(&root, w, index, n))
                .collect();
            // Ours (eq. 11 E-step) and the authors' E-step with their λ = 1.
            for (v, likelihood) in [Likelihood::Eq11, Likelihood::Authors]
                .into_iter()
                .enumerate()
            {
                let settings = ClusterSettings {
                    em: EmSettings {
                        restarts: 10,
                        likelihood,
                        lambda: 1.0,
                        ..EmSettings::default()
                    },
                    search: Search::Em,
                    ..ClusterSettings::default()
                };
                let c = cluster::cluster(&experts, 2, &settings).unwrap();
                total[v] += gridworld_score(&c.em.responsibilities);
                if same_partition(&c.labels, &[0, 1, 1]) {
                    perfect[v] += 1;
                }
            }
        }
        eprintln!(
            "gridworld n={n}: mean score eq11 {:.4}, authors' E-step {:.4} (published {:.4}); \
             partition right {}/20 and {}/20 (published ≈3 in {}/20)",
            total[0] / 20.0,
            total[1] / 20.0,
            published_means[col],
            perfect[0],
            perfect[1],
            published_perfect[col]
        );
        // At least as often right as the authors' runs, less one.
        assert!(
            perfect[0] + 1 >= published_perfect[col],
            "n={n}: only {}/20 recovered",
            perfect[0]
        );
    }
}

fn highway_experts(root: &std::path::Path, cov: CovarianceKind) -> Vec<Expert> {
    [
        "Alice", "Bob", "Carol", "Chuck", "Craig", "Dan", "Erin", "Eve", "Grace", "Judy",
    ]
    .iter()
    .map(|a| {
        let jac = load_jacobians(&root.join(format!("highway/{a}/jacobians.npy"))).unwrap();
        let (jac, _) = jac.filter_zero_params(1e-8).unwrap();
        Expert::from_jacobians(a, &jac, cov, &SimplexSettings::default()).unwrap()
    })
    .collect()
}

#[test]
fn highway_soft_em_keeps_the_results_it_had_before_the_speed_ups() {
    // Soft EM (100 restarts, eq. 11 and the authors' E-step) against the figures the binary
    // before the analytic Hessian, the AVX2 kernels, joining end points and the 1e-8 term
    // threshold gave (the speed-ups may move EM's own figures by no more than its tolerance,
    // max |Δz| ≤ 1e-7, and must leave the reported clustering as it was).
    let Some(root) = reference_or_skip("highway") else {
        return;
    };
    let experts = highway_experts(&root, CovarianceKind::Authors);
    let want_groups = [
        vec!["Alice", "Eve", "Grace"],
        vec!["Bob", "Carol", "Chuck", "Dan", "Erin"],
        vec!["Craig"],
        vec!["Judy"],
    ];
    let cases = [
        (
            Likelihood::Eq11,
            -106.61232354901126,
            [
                [0.7583534685563538, 0.0, 0.24164653144364617],
                [0.09115539721863467, 0.0, 0.9088446027813654],
                [1.0, 0.0, 0.0],
                [0.19099536261769184, 0.8090046373823082, 0.0],
            ],
        ),
        (
            Likelihood::Authors,
            -190.0339704975374,
            [
                [0.758142024077795, 0.0, 0.24185797592220504],
                [0.09116803624366371, 0.0, 0.9088319637563363],
                [1.0, 0.0, 0.0],
                [0.18850346819841846, 0.8114965318015815, 0.0],
            ],
        ),
    ];
    for (likelihood, score, soft_weights) in cases {
        let settings = ClusterSettings {
            search: Search::Em,
            em: EmSettings {
                restarts: 100,
                likelihood,
                ..EmSettings::default()
            },
            ..ClusterSettings::default()
        };
        let c = cluster::cluster(&experts, 4, &settings).unwrap();
        let mut groups: Vec<Vec<&str>> = c
            .clusters
            .iter()
            .map(|cl| {
                let mut m: Vec<&str> = cl.members.iter().map(String::as_str).collect();
                m.sort();
                m
            })
            .collect();
        groups.sort();
        assert_eq!(groups, want_groups, "{likelihood:?}");
        assert!(
            (c.total_loss - 190.03085084291533).abs() < 1e-9 * 190.0,
            "{likelihood:?}: total loss {}",
            c.total_loss
        );
        assert!(
            (c.em.score - score).abs() < 1e-8 * score.abs(),
            "{likelihood:?}: EM score {} vs {score}",
            c.em.score
        );
        for w in &soft_weights {
            let nearest =
                c.em.weights
                    .iter()
                    .map(|v| l1(v, w))
                    .fold(f64::INFINITY, f64::min);
            assert!(
                nearest < 1e-6,
                "{likelihood:?}: EM ω {w:?} moved by {nearest}"
            );
        }
        assert!(c.em.joined_restarts > 0, "{likelihood:?}: nothing joined");
    }
}

#[test]
fn highway_exact_search_matches_the_published_clusters_with_a_lower_loss() {
    let Some(root) = reference_or_skip("highway") else {
        return;
    };
    let text = std::fs::read_to_string(root.join("highway/published_results.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let published = &json["mi_sigma_girl_k4"];
    let published_loss = published["total_loss"].as_f64().unwrap();
    let experts = highway_experts(&root, CovarianceKind::Authors);
    let settings = ClusterSettings {
        search: Search::Exact,
        em: EmSettings {
            restarts: 100,
            hard: true,
            likelihood: Likelihood::Authors,
            ..EmSettings::default()
        },
        ..ClusterSettings::default()
    };
    let c = cluster::cluster(&experts, 4, &settings).unwrap();
    eprintln!(
        "highway exact k=4: loss {} (published {published_loss}); {:?}",
        c.total_loss,
        c.clusters
            .iter()
            .map(|cl| (&cl.members, &cl.weights))
            .collect::<Vec<_>>()
    );
    assert!(
        c.total_loss <= published_loss,
        "{} > {published_loss}",
        c.total_loss
    );
    for pc in published["clusters"].as_array().unwrap() {
        let mut want: Vec<String> = pc["agents"]
            .as_array()
            .unwrap()
            .iter()
            .map(|a| a.as_str().unwrap().to_string())
            .collect();
        want.sort();
        let found = c
            .clusters
            .iter()
            .find(|cl| {
                let mut m = cl.members.clone();
                m.sort();
                m == want
            })
            .unwrap_or_else(|| panic!("published cluster {want:?} not found"));
        let w: Vec<f64> = pc["weights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(
            l1(&found.weights, &w) < 0.01,
            "{want:?}: {:?} vs {w:?}",
            found.weights
        );
    }
    // Soft EM with the eq. 11 E-step lands on the same partition.
    let soft = ClusterSettings {
        search: Search::Em,
        em: EmSettings {
            restarts: 10,
            ..EmSettings::default()
        },
        ..ClusterSettings::default()
    };
    let s = cluster::cluster(&experts, 4, &soft).unwrap();
    assert!(
        same_partition(&s.labels, &c.labels),
        "{:?} vs {:?}",
        s.labels,
        c.labels
    );
}

#[test]
fn highway_kmeans_baseline_matches_the_published_table() {
    let Some(root) = reference_or_skip("highway") else {
        return;
    };
    let text = std::fs::read_to_string(root.join("highway/published_results.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let names = [
        "Alice", "Bob", "Carol", "Chuck", "Craig", "Dan", "Erin", "Eve", "Grace", "Judy",
    ];
    let points: Vec<Vec<f64>> = names
        .iter()
        .map(|n| {
            json["feature_expectations"]["values"][n]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect();
    let km = cluster::kmeans::kmeans(&points, 4, 10, 0, 300);
    let mut got: Vec<Vec<&str>> = (0..4)
        .map(|j| {
            let mut g: Vec<&str> = (0..10)
                .filter(|&i| km.labels[i] == j)
                .map(|i| names[i])
                .collect();
            g.sort();
            g
        })
        .collect();
    got.sort();
    let mut want: Vec<Vec<&str>> = json["fe_kmeans_k4"]["clusters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            let mut v: Vec<&str> = g
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_str().unwrap())
                .collect();
            v.sort();
            v
        })
        .collect();
    want.sort();
    assert_eq!(got, want);
}

/// The gridworld experts center, up and border of dataset 1 (100 trajectories each), the
/// authors' covariance: the case of issue 13, where 100 soft-EM restarts put all three experts in
/// one cluster (partition loss 25.4109) while the best partition is {center, up}, {border}
/// (25.3818).
fn gridworld_dataset_1(root: &std::path::Path) -> Vec<Expert> {
    ["center", "up", "border"]
        .iter()
        .map(|w| {
            let jac = load_jacobians(&root.join(format!("gridworld/{w}/dataset_1.npy"))).unwrap();
            let (jac, _) = jac.filter_zero_params(1e-8).unwrap();
            Expert::from_jacobians(
                w,
                &jac,
                CovarianceKind::Authors,
                &SimplexSettings::default(),
            )
            .unwrap()
        })
        .collect()
}

#[test]
fn gridworld_default_search_is_exact_and_finds_the_least_loss_partition() {
    let Some(root) = reference_or_skip("gridworld") else {
        return;
    };
    let experts = gridworld_dataset_1(&root);
    let c = cluster::cluster(&experts, 2, &ClusterSettings::default()).unwrap();
    assert_eq!(c.search_requested, Search::Auto);
    assert_eq!(c.search, Search::Exact, "S(3, 2) = 3 partitions");
    assert_eq!(c.partitions, 3);
    assert!(c.exact.is_some());
    assert!(
        (c.total_loss - 25.3818).abs() < 1e-3,
        "total loss {}",
        c.total_loss
    );
    let members: Vec<Vec<String>> = c.clusters.iter().map(|cl| cl.members.clone()).collect();
    assert_eq!(members, vec![vec!["center", "up"], vec!["border"]]);
    // EM's own answer (before the repair) is the one-cluster partition of the issue.
    assert_eq!(c.em.empty_clusters, 1);
    assert!(
        (c.em.partition_loss - 25.4109).abs() < 1e-3,
        "{}",
        c.em.partition_loss
    );
}

#[test]
fn gridworld_em_never_returns_an_empty_cluster() {
    let Some(root) = reference_or_skip("gridworld") else {
        return;
    };
    let experts = gridworld_dataset_1(&root);
    let settings = ClusterSettings {
        search: Search::Em,
        ..ClusterSettings::default()
    };
    let c = cluster::cluster(&experts, 2, &settings).unwrap();
    assert_eq!(c.search, Search::Em);
    assert!(c.exact.is_none());
    assert!(
        c.clusters.iter().all(|cl| !cl.members.is_empty()),
        "{:?}",
        c.clusters
    );
    // EM left a cluster empty; the repair's partition is no worse (here: the exact optimum).
    assert_eq!(c.em.empty_clusters, 1);
    assert!(c.em.repair_moves >= 1);
    assert!(c.total_loss <= c.em.partition_loss * (1.0 + 1e-12));
    assert!((c.em.repaired_loss - c.total_loss).abs() <= 1e-12 * c.total_loss);
    assert!(
        (c.total_loss - 25.3818).abs() < 1e-3,
        "total loss {}",
        c.total_loss
    );
    // The command reports the search in its JSON and its text header.
    let g = root.join("gridworld");
    let spec = |w: &str| format!("{w}={}", g.join(format!("{w}/dataset_1.npy")).display());
    let base = [
        "--jacobians".to_string(),
        "--covariance".into(),
        "authors".into(),
        "-k".into(),
        "2".into(),
        "--expert".into(),
        spec("center"),
        "--expert".into(),
        spec("up"),
        "--expert".into(),
        spec("border"),
    ];
    let args = |extra: &[&str]| -> Vec<String> {
        base.iter()
            .cloned()
            .chain(extra.iter().map(|s| s.to_string()))
            .collect()
    };
    let run = |a: Vec<String>| {
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        run_cli(&a)
    };
    let (ok, out, err) = run(args(&["--json"]));
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["search"]["used"], "exact");
    assert_eq!(v["search"]["requested"], "auto");
    assert_eq!(v["search"]["partitions"], 3);
    assert!((v["total_loss"].as_f64().unwrap() - 25.3818).abs() < 1e-3);
    let (ok, out, err) = run(args(&["--search", "em", "--json"]));
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["search"]["used"], "em");
    assert_eq!(v["search"]["restarts"], 100);
    assert_eq!(v["search"]["seed"], 0);
    for cl in v["clusters"].as_array().unwrap() {
        assert!(!cl["members"].as_array().unwrap().is_empty(), "{cl}");
    }
    let (ok, out, err) = run(args(&[]));
    assert!(ok, "{err}");
    let header = out.lines().next().unwrap();
    assert!(
        header.contains("search: exact (auto: S(m,k) = 3 ≤ 1000)"),
        "{header}"
    );
    let (ok, out, _) = run(args(&["--search", "em"]));
    assert!(ok);
    let header = out.lines().next().unwrap();
    assert!(
        header.contains("search: EM, 100 restarts, seed 0 (as asked)"),
        "{header}"
    );
    assert!(!out.contains("(empty)"), "{out}");
}

#[test]
fn the_repair_fills_empty_clusters_without_raising_the_loss() {
    let (experts, truth) = synthetic_experts(2, 3, 0.05, 21);
    let simplex = SimplexSettings::default();
    let mut cache = GroupCache::new();
    // Everyone in cluster 0: clusters 1 and 2 empty.
    let all = vec![0; experts.len()];
    let (before, _) = cluster::loss::partition_loss(&experts, &all, 3, &simplex, &mut cache);
    let (labels, moves) = cluster::repair_empty(&experts, all, 3, &simplex, &mut cache);
    assert!(moves >= 2);
    for j in 0..3 {
        assert!(labels.contains(&j), "{labels:?}");
    }
    let (after, _) = cluster::loss::partition_loss(&experts, &labels, 3, &simplex, &mut cache);
    assert!(after <= before, "{after} > {before}");
    // A local minimum of single moves: no expert (from a cluster of ≥ 2) lowers the loss by
    // moving. (Not necessarily the truth: from everyone-in-one, single moves can stall.)
    for i in 0..labels.len() {
        if labels.iter().filter(|&&l| l == labels[i]).count() < 2 {
            continue;
        }
        for to in (0..3).filter(|&h| h != labels[i]) {
            let mut trial = labels.clone();
            trial[i] = to;
            let (l, _) = cluster::loss::partition_loss(&experts, &trial, 3, &simplex, &mut cache);
            assert!(
                l >= after * (1.0 - 1e-12),
                "moving {i} to {to}: {l} < {after}"
            );
        }
    }
    // Started from a partition one move from the truth, it reaches the truth.
    let mut near = truth.clone();
    near[0] = truth[1];
    let (labels, _) = cluster::repair_empty(&experts, near, 3, &simplex, &mut cache);
    assert!(same_partition(&labels, &truth), "{labels:?} vs {truth:?}");
}

#[test]
fn em_and_exact_agree_on_a_small_synthetic_case() {
    let (experts, truth) = synthetic_experts(2, 2, 0.05, 31);
    let run = |search| {
        let settings = ClusterSettings {
            search,
            em: EmSettings {
                restarts: 10,
                ..EmSettings::default()
            },
            ..ClusterSettings::default()
        };
        cluster::cluster(&experts, 2, &settings).unwrap()
    };
    let (em, ex, auto) = (run(Search::Em), run(Search::Exact), run(Search::Auto));
    assert_eq!(
        (em.search, ex.search, auto.search),
        (Search::Em, Search::Exact, Search::Exact)
    );
    assert!(same_partition(&em.labels, &truth), "{:?}", em.labels);
    assert!(same_partition(&ex.labels, &em.labels));
    assert!((em.total_loss - ex.total_loss).abs() <= 1e-9 * ex.total_loss);
    assert_eq!(auto.labels, ex.labels);
}

/// The measurement behind [`cluster::AUTO_EXACT_MAX_PARTITIONS`] (docs/cluster.md): the time of
/// the exact search without pruning (every partition summed, every group it needs solved) per
/// partition, on synthetic experts and on the highway drivers.
/// `cargo test --release --test cluster -- --ignored --nocapture exact_search_cost`
#[test]
#[ignore = "a measurement, run by hand"]
fn exact_search_cost() {
    let simplex = SimplexSettings::default();
    let unpruned = ExactSettings {
        prune: false,
        ..ExactSettings::default()
    };
    let time = |experts: &[Expert], k: usize, what: &str| {
        for (name, s) in [
            ("unpruned", &unpruned),
            ("pruned", &ExactSettings::default()),
        ] {
            let mut cache = GroupCache::new();
            let t = std::time::Instant::now();
            let r = exact::exact(experts, k, &simplex, s, &mut cache, None).unwrap();
            let dt = t.elapsed().as_secs_f64();
            eprintln!(
                "{what} m={} k={k} {name}: S = {}, {:.3} s, {} groups solved, {:.1} µs/partition, \
                 {:.2} ms/group",
                experts.len(),
                r.partitions,
                dt,
                r.groups_solved,
                1e6 * dt / r.partitions as f64,
                1e3 * dt / r.groups_solved.max(1) as f64
            );
        }
    };
    let (synthetic, _) = synthetic_experts(3, 3, 0.3, 2);
    for k in [2, 3, 4] {
        time(&synthetic[..8], k, "synthetic (d = 6, n = 40)");
    }
    if let Some(root) = reference_or_skip("gridworld") {
        time(&gridworld_dataset_1(&root), 2, "gridworld dataset 1");
    }
    if let Some(root) = reference_or_skip("highway") {
        let h = highway_experts(&root, CovarianceKind::Authors);
        time(&h[..8], 3, "highway (first 8 drivers)");
        time(&h, 2, "highway");
    }
}

#[test]
fn the_evaluation_memo_returns_the_objective_bit_for_bit() {
    use regimewatch::girl::SimplexObjective;
    let (experts, _) = synthetic_experts(1, 2, 0.3, 41);
    let e = &experts[0];
    let mut rs = rng::seeded(5);
    for _ in 0..200 {
        let raw: Vec<f64> = (0..3).map(|_| rng::uniform(&mut rs)).collect();
        let s: f64 = raw.iter().sum();
        let w: Vec<f64> = raw.iter().map(|x| x / s).collect();
        let direct = e.objective().value(&w);
        let mut g_direct = [0.0; 3];
        let vg_direct = e.objective().value_grad(&w, &mut g_direct);
        // Value first (memo without gradient), then value and gradient, then both again.
        for _ in 0..2 {
            assert_eq!(e.loss(&w).to_bits(), direct.to_bits());
            let mut g = [0.0; 3];
            assert_eq!(e.loss_grad(&w, &mut g).to_bits(), vg_direct.to_bits());
            assert_eq!(g.map(f64::to_bits), g_direct.map(f64::to_bits));
            assert_eq!(vg_direct.to_bits(), direct.to_bits());
        }
    }
}
