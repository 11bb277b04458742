//! The documentation generated from a table: `documentation/index.html` of the FMU and the
//! Markdown table of the README.

use crate::{format_real, Causality, Interface, Variable};
use std::fmt::Write as _;

impl Interface {
    /// `documentation/index.html`: the variables with causality, units and start values.
    pub fn documentation_html(&self) -> String {
        let esc = |t: &str| t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;");
        let mut s = String::new();
        let _ = write!(
            s,
            "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{0}</title>\n<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}table{{border-collapse:collapse}}td,th{{border:1px solid #aaa;padding:.2em .5em;text-align:left}}</style></head><body>\n<h1>{0}</h1>\n<p>{1}</p>\n<p>FMI 2.0 Co-Simulation, modelIdentifier <code>{2}</code>, GUID <code>{3}</code>.</p>\n",
            esc(&self.model.name),
            esc(&self.model.description),
            esc(&self.model.model_identifier),
            self.guid()
        );
        for (title, pred) in [
            ("Inputs", Causality::Input),
            ("Outputs", Causality::Output),
            ("Parameters", Causality::Parameter),
            ("Calculated parameters", Causality::CalculatedParameter),
            ("Local variables", Causality::Local),
        ] {
            let rows: Vec<(usize, &Variable)> = self.variables.iter().enumerate().filter(|(_, v)| v.causality == pred).collect();
            if rows.is_empty() {
                continue;
            }
            let _ = writeln!(s, "<h2>{title}</h2>\n<table><tr><th>name</th><th>vr</th><th>type</th><th>variability</th><th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>");
            for (vr, v) in rows {
                let start = if v.has_start() { v.start_string().unwrap_or_default() } else { String::new() };
                let _ = writeln!(
                    s,
                    "<tr><td><code>{}</code></td><td>{vr}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                    esc(&v.name),
                    v.ty.as_str(),
                    v.variability().as_str(),
                    esc(v.unit.as_deref().unwrap_or("")),
                    esc(&start),
                    v.min.map(format_real).unwrap_or_default(),
                    v.max.map(format_real).unwrap_or_default(),
                    esc(&v.description)
                );
            }
            let _ = writeln!(s, "</table>");
        }
        s.push_str("</body></html>\n");
        s
    }

    /// A Markdown table of the variables (for the README).
    pub fn markdown_table(&self) -> String {
        let mut s = String::from("| name | causality | type | unit | start | description |\n|---|---|---|---|---|---|\n");
        for v in &self.variables {
            let start = if v.has_start() { v.start_string().unwrap_or_default() } else { String::new() };
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} |",
                v.name,
                v.causality.as_str(),
                v.ty.as_str(),
                v.unit.as_deref().unwrap_or(""),
                start,
                v.description.replace('|', "\\|")
            );
        }
        s
    }
}
