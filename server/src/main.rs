//! `voxcast`: `voxcast [serve] [--addr ADDR] [--volume PATH]...` or `voxcast render --out FILE [KEY=VALUE]...`.

fn main() -> std::process::ExitCode {
    match voxcast_server::cli::run(std::env::args_os()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("voxcast: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
