//! `maglev interface <ModelIdentifier>`: the variable table (Markdown) of an FMU, as
//! docs/variables.md shows it.

use anyhow::Context;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Model identifier of the FMU
    #[arg(value_name = "ModelIdentifier", value_parser = clap::builder::PossibleValuesParser::new(models()))]
    pub model: String,
}

fn models() -> Vec<&'static str> {
    maglev_fmu::models::ALL.iter().map(|s| s.model_identifier).collect()
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let spec =
        maglev_fmu::models::ALL.iter().find(|s| s.model_identifier == a.model).with_context(|| format!("unknown model '{}'", a.model))?;
    let iface = fmi2_interface::Interface::from_toml(spec.interface_toml).with_context(|| format!("interface table of {}", a.model))?;
    print!("{}", iface.markdown_table());
    Ok(())
}
