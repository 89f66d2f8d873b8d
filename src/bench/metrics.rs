//! `linksmith bench metrics` (being written).

pub fn run(_reporter: &super::Reporter, _quick: bool) -> anyhow::Result<()> {
    anyhow::bail!("`linksmith bench metrics` is not built yet")
}
