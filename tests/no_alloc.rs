//! The step loop does not allocate: a counting global allocator proves it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use pdl_core::params::{Method, Params};
use pdl_core::solver::integrate;
use pdl_core::system::valve::ValveSystem;
use pdl_core::valve_run::simulate_system;

struct Counting;

thread_local! {
    // Per thread, so the test harness's own threads cannot add to a measurement.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count_one() {
    // `try_with`: the allocator may be called while the thread's locals are being torn down.
    let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.with(Cell::get);
    f();
    ALLOCATIONS.with(Cell::get) - before
}

#[test]
fn integration_allocates_nothing_and_kpis_allocate_once_per_run() {
    for method in Method::ALL {
        let mut p = Params::default();
        p.solver.method = method;
        let sys = ValveSystem::new(&p);
        let mut steps = 0;
        let n = allocations_during(|| {
            let sol = integrate(&sys, 0.0, sys.initial_state(), p.inputs.t_end_s, &p.solver, &mut ()).unwrap();
            steps = sol.stats.accepted;
        });
        assert!(steps > 100, "a real run");
        assert_eq!(n, 0, "{}: {n} allocations in {steps} steps", method.name());

        // With the KPI tracker: one buffer per run, whatever the number of steps.
        let count = |rtol: f64| {
            let mut q = p.clone();
            q.solver.rtol = rtol;
            q.solver.atol = rtol;
            let mut steps = 0;
            let n = allocations_during(|| steps = simulate_system(&sys, &q, &mut ()).unwrap().stats.accepted);
            (n, steps)
        };
        let (n_loose, s_loose) = count(1e-4);
        let (n_tight, s_tight) = count(1e-9);
        assert!(s_tight > 2 * s_loose, "{s_tight} vs {s_loose}");
        assert_eq!(n_loose, n_tight, "{}: allocations grow with steps", method.name());
        assert!(n_loose <= 1, "{}: {n_loose}", method.name());
    }
}
