//! `marlas._core`: the Rust half of the `marlas` Python package. It links the MARLAS cores
//! without their network feature (no zenoh, no tokio): the world and brains of `marlas sim`
//! (`env`), the run specs (`keys`), the in-process episode (`sim`) and policy files (`policy`).
//! The Python half (`python/marlas/`) wraps these in a PettingZoo `ParallelEnv` and numpy arrays.

use std::path::PathBuf;

use marlas_agent::{Controller, Selection};
use marlas_coordinator::scenario::Scenario;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

mod env;
mod keys;
mod policy;

create_exception!(
    _core,
    MarlasError,
    PyValueError,
    "A refused key, value or file (the message names it), or a run that cannot start."
);

/// One episode as `marlas sim` runs it, with the run-spec keys in `keys`; returns its
/// summary.json. With `out`, the output folder of `marlas sim --out OUT` is written too.
#[pyfunction]
#[pyo3(signature = (keys, out=None))]
fn sim(py: Python<'_>, keys: &Bound<'_, PyDict>, out: Option<PathBuf>) -> PyResult<String> {
    let what = "marlas.sim";
    let spec = keys::spec_of(keys, what, None)?;
    let fail = |e: anyhow::Error| MarlasError::new_err(format!("{what}: {e:#}"));
    py.detach(move || {
        let summary = match out {
            Some(out) => {
                // The resolved spec resolves to itself: the same run as these keys.
                let args = marlas_launch::sim::SimArgs {
                    run: spec.run.clone(),
                    robots: marlas_launch::sim::ControllerArgs {
                        controller: spec.controller,
                        policy: spec.policy.clone(),
                    },
                    out,
                    gif: marlas_coordinator::extras::GifArgs { gif: false, gif_every: 5 },
                };
                marlas_launch::sim::run(&args)?
            }
            None => {
                let scenario = Scenario::from_args(&spec.run)?;
                let controller = Controller::of(spec.controller, spec.policy.as_deref())?;
                let mut world = scenario.world();
                marlas_launch::episode::run(&mut world, &controller, Selection::Argmax, true, &mut ())
                    .map_err(|e| anyhow::anyhow!("the robots refused the setup: {e}"))?;
                let mut summary = world.summary(controller.name(), &scenario.field_name);
                summary.spec = Some(spec);
                summary
            }
        };
        Ok(marlas_coordinator::output::summary_json(&summary))
    })
    .map_err(fail)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MarlasError", m.py().get_type::<MarlasError>())?;
    m.add_function(wrap_pyfunction!(sim, m)?)?;
    m.add_function(wrap_pyfunction!(policy::load_policy, m)?)?;
    m.add_function(wrap_pyfunction!(policy::save_policy, m)?)?;
    m.add_class::<env::Env>()?;
    m.add_class::<policy::Network>()?;
    m.add("SHIPPED_POLICY", pyo3::types::PyBytes::new(m.py(), marlas_agent::policy::SHIPPED_MARLAS))?;
    Ok(())
}
