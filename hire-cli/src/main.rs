fn main() -> std::process::ExitCode {
    hire_cli::main()
}
