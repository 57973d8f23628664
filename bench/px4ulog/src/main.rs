use std::time::Instant;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args[1].parse().unwrap();
    for path in &args[2..] {
        let mut best = f64::INFINITY;
        for _ in 0..n {
            let t = Instant::now();
            let parsed = px4_ulog::full_parser::read_file(path);
            let dt = t.elapsed().as_secs_f64();
            std::hint::black_box(&parsed);
            if dt < best { best = dt; }
        }
        println!("{} {}", path, best);
    }
}
