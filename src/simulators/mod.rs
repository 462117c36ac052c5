//! Simulators with a known truth, for studies and benchmarks (not only tests): the
//! linear–quadratic–Gaussian problems of [`lqg`], whose optimal policy, Jacobian and reward
//! weights are known exactly (`bench detection`'s LQ scenarios, the examples, the tests).
//! Beside them, the calibrated Lake Como simulator is `como::simulate` (feature `como`) and the
//! real-hydrology null of a ResOpsUS dam is [`crate::resops::simulate`].

pub mod lqg;
