//! `linksmith completions SHELL` and `linksmith man`: shell completion scripts and the manual
//! page, generated from the same argument definitions the parser uses.

use clap::CommandFactory;

/// Writes the completion script for `shell` to stdout.
pub fn completions<C: CommandFactory>(shell: clap_complete::Shell) -> anyhow::Result<()> {
    let mut command = C::command();
    let mut script = Vec::new();
    clap_complete::generate(shell, &mut command, "linksmith", &mut script);
    write_all(&script)
}

/// Writes the manual page (roff) to stdout: `linksmith man > linksmith.1`.
pub fn man<C: CommandFactory>() -> anyhow::Result<()> {
    let mut page = Vec::new();
    clap_mangen::Man::new(C::command()).render(&mut page)?;
    write_all(&page)
}

fn write_all(bytes: &[u8]) -> anyhow::Result<()> {
    // Both generators write UTF-8.
    out!("{}", String::from_utf8_lossy(bytes))
}
