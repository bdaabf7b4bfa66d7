//! Project automation behind `cargo xtask`.

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    eprintln!("cargo xtask {}: no tasks exist yet (the reproduction suite comes with the xtask issue)", args.join(" "));
    std::process::exit(2);
}
