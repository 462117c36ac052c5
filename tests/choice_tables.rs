//! Every setting chosen by name (`regimewatch::Choice`): its table is complete, its names are
//! unique, and parsing inverts printing.

use regimewatch::Choice;

fn round_trip<T: Choice + std::fmt::Debug + std::str::FromStr + std::fmt::Display>() {
    let names: Vec<&str> = T::names().collect();
    for (i, n) in names.iter().enumerate() {
        assert!(!names[..i].contains(n), "{} named twice: {n}", T::WHAT);
    }
    for &(v, name, _) in T::CHOICES {
        assert_eq!(v.to_string(), name);
        assert_eq!(T::from_name(name).unwrap(), v);
    }
    assert!(T::from_name("no-such-value").is_err());
}

#[test]
fn tables_round_trip() {
    round_trip::<regimewatch::gradient::Baseline>();
    round_trip::<regimewatch::girl::Method>();
    round_trip::<regimewatch::girl::CovarianceKind>();
    round_trip::<regimewatch::fit::PolicyKind>();
    round_trip::<regimewatch::policy::Activation>();
    round_trip::<regimewatch::cluster::em::Likelihood>();
    round_trip::<regimewatch::cluster::em::Init>();
    round_trip::<regimewatch::cost::registry::CostKind>();
    #[cfg(feature = "transport")]
    round_trip::<regimewatch::transport::FlowControl>();
}
