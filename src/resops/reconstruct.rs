//! Missing inflow (and, where the inflow is the file's, missing release) reconstructed by mass
//! balance, as hydrologists do (starfit's `back_calc_missing_flows`; Turner et al. 2021): most
//! ResOpsUS records that the three-series rule refuses have storage and release nearly
//! complete and lack only the inflow.
//!
//! Storage is the day's value after that day's flows (the convention of
//! [`super::quality::mass_balance`]): S_t = S_{t−1} + c (I_t − O_t − E_t), c = 0.0864 MCM per
//! m³/s·day. On a day t whose inflow is missing while S_t, S_{t−1} and O_t are known,
//!
//! Î_t = max(0, (S_t − S_{t−1}) / c + O_t + E_t),
//!
//! with E_t the file's evaporation where it has one that day and 0 otherwise. A negative
//! balance (storage noise, seepage or an unmeasured outlet) cannot be an inflow: it is set to 0
//! and counted. The first day of the record, days whose storage of the day before is missing,
//! and days whose storage (that day's or the day before's) is ≤ 0 stay missing: an empty or
//! not-yet-filled reservoir, or a placeholder 0 (ResOpsUS 872 before it filled), gives no
//! balance. Every reconstructed day is flagged in
//! [`DailySeries::inflow_reconstructed`], so that each water year's count reaches its warning and
//! the JSON summary ([`super::years`]).

use super::quality::MCM_PER_CMS_DAY;
use super::record::DailySeries;

/// What [`inflow`] or [`outflow`] did to a record.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Reconstruction {
    /// Days whose value was reconstructed.
    pub days: usize,
    /// Of those, days whose balance was negative and set to 0.
    pub clipped: usize,
    /// Of those, days that used the file's evaporation.
    pub with_evaporation: usize,
}

/// Reconstructs every missing inflow that the mass balance gives (module docs), in place.
pub fn inflow(record: &mut DailySeries) -> Reconstruction {
    reconstruct(record, Series::Inflow)
}

/// Reconstructs every missing release that the mass balance gives, in place, from the file's
/// own inflow (never from a reconstructed one):
/// Ô_t = max(0, I_t − (S_t − S_{t−1}) / c − E_t). The release is the operator's decision, so
/// a record whose release is reconstructed says so in every year's warning.
pub fn outflow(record: &mut DailySeries) -> Reconstruction {
    reconstruct(record, Series::Outflow)
}

#[derive(Clone, Copy, PartialEq)]
enum Series {
    Inflow,
    Outflow,
}

fn reconstruct(record: &mut DailySeries, series: Series) -> Reconstruction {
    let mut done = Reconstruction::default();
    for t in 1..record.len() {
        let (missing, other) = match series {
            Series::Inflow => (record.inflow[t], record.outflow[t]),
            Series::Outflow => (record.outflow[t], record.inflow[t]),
        };
        if missing.is_some() {
            continue;
        }
        let (Some(s), Some(s_prev), Some(other)) =
            (record.storage[t], record.storage[t - 1], other)
        else {
            continue;
        };
        if !(s > 0.0 && s_prev > 0.0)
            || (series == Series::Outflow && record.inflow_reconstructed[t])
        {
            continue;
        }
        let e = record
            .evaporation
            .as_ref()
            .and_then(|ev| ev[t])
            .filter(|e| e.is_finite() && *e >= 0.0);
        let change = (s - s_prev) / MCM_PER_CMS_DAY;
        let balance = match series {
            Series::Inflow => change + other + e.unwrap_or(0.0),
            Series::Outflow => other - change - e.unwrap_or(0.0),
        };
        if balance < 0.0 {
            done.clipped += 1;
        }
        if e.is_some() {
            done.with_evaporation += 1;
        }
        match series {
            Series::Inflow => {
                record.inflow[t] = Some(balance.max(0.0));
                record.inflow_reconstructed[t] = true;
            }
            Series::Outflow => {
                record.outflow[t] = Some(balance.max(0.0));
                record.outflow_reconstructed[t] = true;
            }
        }
        done.days += 1;
    }
    done
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(
        storage: &[Option<f64>],
        inflow: &[Option<f64>],
        outflow: &[Option<f64>],
        evaporation: Option<Vec<Option<f64>>>,
    ) -> DailySeries {
        DailySeries {
            first_day: 0,
            storage: storage.to_vec(),
            inflow: inflow.to_vec(),
            outflow: outflow.to_vec(),
            elevation: None,
            evaporation,
            inflow_reconstructed: vec![false; storage.len()],
            outflow_reconstructed: vec![false; storage.len()],
        }
    }

    #[test]
    fn a_missing_inflow_closes_the_balance_and_known_inflows_are_untouched() {
        // Day 1: storage rises by 0.0864 MCM (1 m³/s for a day) while 2 m³/s leave: I = 3.
        // Day 2: storage falls by 5 m³/s·day with 1 m³/s leaving: balance −4 → 0 (clipped).
        // Day 3: 0.5 m³/s evaporate: I = 0 + 1 + 0.5.
        let c = MCM_PER_CMS_DAY;
        let mut r = record(
            &[
                Some(10.0),
                Some(10.0 + c),
                Some(10.0 - 4.0 * c),
                Some(10.0 - 4.0 * c),
            ],
            &[Some(7.0), None, None, None],
            &[Some(1.0), Some(2.0), Some(1.0), Some(1.0)],
            Some(vec![None, None, None, Some(0.5)]),
        );
        let done = inflow(&mut r);
        assert_eq!(
            done,
            Reconstruction {
                days: 3,
                clipped: 1,
                with_evaporation: 1
            }
        );
        assert_eq!(r.inflow[0], Some(7.0));
        assert!((r.inflow[1].unwrap() - 3.0).abs() < 1e-9);
        assert_eq!(r.inflow[2], Some(0.0));
        assert!((r.inflow[3].unwrap() - 1.5).abs() < 1e-9);
        assert_eq!(r.inflow_reconstructed, vec![false, true, true, true]);
    }

    #[test]
    fn a_missing_release_closes_the_balance_from_the_files_inflow_only() {
        // Day 1: storage rises by 1 m³/s·day with 3 m³/s coming in: O = 2. Day 2: the inflow
        // is missing too, so neither is reconstructed from the other.
        let c = MCM_PER_CMS_DAY;
        let mut r = record(
            &[Some(10.0), Some(10.0 + c), Some(10.0 + c)],
            &[Some(1.0), Some(3.0), None],
            &[Some(1.0), None, None],
            None,
        );
        assert_eq!(inflow(&mut r).days, 0);
        let done = outflow(&mut r);
        assert_eq!(done.days, 1);
        assert!((r.outflow[1].unwrap() - 2.0).abs() < 1e-9);
        assert_eq!(r.outflow[2], None);
        assert_eq!(r.outflow_reconstructed, vec![false, true, false]);
    }

    #[test]
    fn without_the_storage_of_the_day_before_or_the_release_the_inflow_stays_missing() {
        // Day 2 lacks the release, day 4 the storage of the day before, days 5 and 6 have an
        // empty (placeholder) storage.
        let mut r = record(
            &[
                None,
                Some(10.0),
                Some(10.0),
                None,
                Some(10.0),
                Some(0.0),
                Some(0.0),
            ],
            &[None; 7],
            &[
                Some(1.0),
                Some(1.0),
                None,
                Some(1.0),
                Some(1.0),
                Some(0.0),
                Some(0.0),
            ],
            None,
        );
        let done = inflow(&mut r);
        assert_eq!(done.days, 0);
        assert!(r.inflow.iter().all(Option::is_none));
        assert!(r.inflow_reconstructed.iter().all(|&b| !b));
    }
}
