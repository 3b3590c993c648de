//! detmath's accuracy over 10⁷ points per function (and the edge cases) against 192-bit
//! references (astro-float), and its distance from this platform's libm. Run with
//! `cargo run --release -p eant-common --example detmath_accuracy [-- POINTS [NAMES]]`
//! (NAMES: a comma-separated subset such as `tanh,sin`); about 25 minutes on two cores for
//! the default 10⁷ points of all six.

#[path = "../tests/support/reference.rs"]
mod reference;

use reference::{Function, Reference, edge_cases, points};

/// The worst error and where, and how many results were correctly rounded (≤ 0.5 ulp).
#[derive(Clone, Copy, Default)]
struct Tally {
    worst: f64,
    worst_at: f64,
    correctly_rounded: u64,
    libm_worst: f64,
    from_libm: u64,
    from_libm_at: f64,
    count: u64,
}

impl Tally {
    fn merge(mut self, other: Tally) -> Tally {
        if other.worst > self.worst {
            (self.worst, self.worst_at) = (other.worst, other.worst_at);
        }
        if other.from_libm > self.from_libm {
            (self.from_libm, self.from_libm_at) = (other.from_libm, other.from_libm_at);
        }
        self.libm_worst = self.libm_worst.max(other.libm_worst);
        self.correctly_rounded += other.correctly_rounded;
        self.count += other.count;
        self
    }
}

fn measure(f: Function, xs: &[f64]) -> Tally {
    let mut reference = Reference::default();
    let (ours, libm) = (f.ours(), f.libm());
    let mut t = Tally::default();
    for &x in xs {
        let (y, l) = (ours(x), libm(x));
        let error = reference.ulp_error(f, x, y);
        if error > t.worst {
            (t.worst, t.worst_at) = (error, x);
        }
        t.correctly_rounded += u64::from(error <= 0.5);
        t.libm_worst = t.libm_worst.max(reference.ulp_error(f, x, l));
        let apart = eant_common::detmath::ulp_distance(y, l);
        if apart > t.from_libm {
            (t.from_libm, t.from_libm_at) = (apart, x);
        }
        t.count += 1;
    }
    t
}

fn main() {
    let count: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("POINTS is a whole number"))
        .unwrap_or(10_000_000);
    let only: Option<Vec<String>> = std::env::args()
        .nth(2)
        .map(|names| names.split(',').map(str::to_string).collect());
    if let Some(names) = &only {
        for name in names {
            assert!(
                Function::ALL.iter().any(|f| f.name() == name),
                "unknown function {name}"
            );
        }
    }
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    for f in Function::ALL {
        if only
            .as_ref()
            .is_some_and(|names| !names.iter().any(|n| n == f.name()))
        {
            continue;
        }
        let start = std::time::Instant::now();
        let mut xs = points(f, count);
        xs.extend(edge_cases(f));
        let chunk = xs.len().div_ceil(threads);
        let t = std::thread::scope(|scope| {
            let handles: Vec<_> = xs
                .chunks(chunk)
                .map(|part| scope.spawn(move || measure(f, part)))
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("no panic"))
                .fold(Tally::default(), Tally::merge)
        });
        println!(
            "{{\"function\":\"{}\",\"points\":{},\"max_ulp\":{:.4},\"max_ulp_at\":{:e},\"correctly_rounded\":{:.6},\"libm_max_ulp\":{:.4},\"max_ulps_from_libm\":{},\"max_from_libm_at\":{:e},\"seconds\":{:.0}}}",
            f.name(),
            t.count,
            t.worst,
            t.worst_at,
            t.correctly_rounded as f64 / t.count as f64,
            t.libm_worst,
            t.from_libm,
            t.from_libm_at,
            start.elapsed().as_secs_f64()
        );
    }
}
