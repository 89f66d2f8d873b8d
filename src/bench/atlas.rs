//! `linksmith bench atlas` (being written).

pub fn run(_reporter: &super::Reporter, _quick: bool) -> anyhow::Result<()> {
    anyhow::bail!("`linksmith bench atlas` is not built yet")
}
