fn main() {
    hire_cli::main()
}
