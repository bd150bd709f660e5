//! The TOML file `train --config` reads: `device` (above the sections: `"cpu"`,
//! `"wgpu"`, `"wgpu:0,wgpu:1"`, see [`crate::device`]), `[model]` sizes, `[train]`
//! schedule and weights, `[data]` preprocessing. Every key is optional and defaults as documented
//! in `model::config` and `dataset::DataConfig`; an unknown key is an error, so a typo
//! never silently trains the default. The class count and pose size come from the
//! data, not the file.

use crate::dataset::DataConfig;
use crate::device::DeviceSet;
use crate::model::{ModelConfig, TrainConfig};
use crate::train::TrainingSet;
use serde::{Serialize, de::DeserializeOwned};
use std::path::Path;

#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    /// `[model]` as given; `classes`, `pose_dim` and `rotation_dim` are filled in from
    /// the data.
    pub model: toml::Table,
    pub train: TrainConfig,
    pub data: DataConfig,
    /// The devices to train on; `None`: the CPU, unless `train --device` names some.
    pub device: Option<DeviceSet>,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            device: None,
            model: toml::Table::new(),
            train: TrainConfig::new(),
            data: DataConfig::default(),
        }
    }
}

/// Overlays `given` on the defaults, refusing keys the defaults do not have.
fn overlay<T: Serialize + DeserializeOwned>(
    defaults: &T,
    given: Option<&toml::Value>,
    section: &str,
) -> Result<T, String> {
    let mut table = toml::Table::try_from(defaults).map_err(|e| e.to_string())?;
    if let Some(given) = given {
        let given = given
            .as_table()
            .ok_or_else(|| format!("[{section}] must be a table"))?;
        for (k, v) in given {
            if !table.contains_key(k) {
                let known: Vec<&String> = table.keys().collect();
                return Err(format!(
                    "unknown key `{k}` in [{section}] (known: {known:?})"
                ));
            }
            table.insert(k.clone(), v.clone());
        }
    }
    toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| format!("[{section}]: {}", e.message()))
}

/// A TOML error as (line, one-line message): toml's own display quotes the source
/// over several lines, and an error must fit on one.
fn located(text: &str, e: &toml::de::Error) -> (Option<usize>, String) {
    let line = e
        .span()
        .map(|span| text[..span.start.min(text.len())].matches('\n').count() + 1);
    (line, e.message().trim().replace('\n', " "))
}

impl RunConfig {
    /// Parses a config; a syntax error starts with `line N: `.
    pub fn parse(text: &str) -> Result<Self, String> {
        Self::parse_located(text).map_err(|(line, message)| match line {
            Some(line) => format!("line {line}: {message}"),
            None => message,
        })
    }

    fn parse_located(text: &str) -> Result<Self, (Option<usize>, String)> {
        let doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| located(text, &e))?;
        Self::from_table(&doc).map_err(|message| (None, message))
    }

    fn from_table(doc: &toml::Table) -> Result<Self, String> {
        for key in doc.keys() {
            if !["device", "model", "train", "data"].contains(&key.as_str()) {
                return Err(format!(
                    "unknown section `{key}` (expected device = \"...\", [model], [train], [data])"
                ));
            }
        }
        let device = match doc.get("device") {
            None => None,
            Some(toml::Value::String(text)) => Some(text.parse::<DeviceSet>()?),
            Some(_) => return Err("`device` must be a string such as \"wgpu\"".into()),
        };
        let model_defaults = ModelConfig::new(1, 1);
        let model: ModelConfig = overlay(&model_defaults, doc.get("model"), "model")?;
        let mut model_table = toml::Table::try_from(&model).map_err(|e| e.to_string())?;
        model_table.remove("classes");
        model_table.remove("pose_dim");
        model_table.remove("rotation_dim");
        let train = overlay(&TrainConfig::new(), doc.get("train"), "train")?;
        super::check_schedule(&train)?;
        Ok(Self {
            device,
            model: model_table,
            train,
            data: overlay(&DataConfig::default(), doc.get("data"), "data")?,
        })
    }

    /// Reads a config file; errors name it, and the line of a syntax error
    /// (`run.toml:3: ...`).
    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse_located(&text).map_err(|(line, message)| match line {
            Some(line) => format!("{}:{line}: {message}", path.display()),
            None => format!("{}: {message}", path.display()),
        })
    }

    /// The model's sizes for data with `classes` classes and `pose_dim` features.
    pub fn model_config(&self, classes: usize, pose_dim: usize) -> Result<ModelConfig, String> {
        let defaults = ModelConfig::new(classes, pose_dim);
        let mut given = self.model.clone();
        given.remove("classes");
        given.remove("pose_dim");
        given.remove("rotation_dim");
        overlay(&defaults, Some(&toml::Value::Table(given)), "model")
    }

    /// What the model's sizes take from the training set itself, set on `model`: the
    /// rotation decoder's feature size from the set's rig, and a `velocity_scale` of 0
    /// replaced by the one measured on the set (so the same data give the same value,
    /// and `--resume` finds it again).
    pub fn fit_to_set(mut model: ModelConfig, set: &TrainingSet) -> ModelConfig {
        if model.rotations {
            let rig = (set.info.rotations.as_ref()).map(|r| &r.rig);
            model.rotation_dim = rig.map_or(0, |r| r.dim());
        }
        if model.velocity_scale == 0.0 {
            model.velocity_scale = 1.0 / set.velocity_rms().max(1e-6);
        }
        model
    }

    /// The whole configuration as TOML, for the run folder (what made this model).
    pub fn to_toml(&self) -> String {
        let mut doc = toml::Table::new();
        if let Some(device) = &self.device {
            doc.insert("device".into(), toml::Value::String(device.to_string()));
        }
        doc.insert("model".into(), toml::Value::Table(self.model.clone()));
        doc.insert(
            "train".into(),
            toml::Value::try_from(&self.train).expect("serialises"),
        );
        doc.insert(
            "data".into(),
            toml::Value::try_from(&self.data).expect("serialises"),
        );
        toml::to_string(&doc).expect("serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlays_defaults_and_refuses_typos() {
        let c = RunConfig::parse(
            "[train]\nstage2_steps = 10\n[model]\nlatent = 4\n[data]\nfps = 20.0\n",
        )
        .unwrap();
        assert_eq!(c.train.stage2_steps, 10);
        assert_eq!(c.train.stage2_batch, 32, "defaults stay");
        assert_eq!(c.data.fps, 20.0);
        let m = c.model_config(11, 51).unwrap();
        assert_eq!((m.classes, m.pose_dim, m.latent, m.noise), (11, 51, 4, 64));
        let e = RunConfig::parse("[train]\nstage2_stpes = 10\n").unwrap_err();
        assert!(e.contains("unknown key `stage2_stpes` in [train]"), "{e}");
        assert!(
            RunConfig::parse("[trian]\n")
                .unwrap_err()
                .contains("unknown section")
        );
        assert!(RunConfig::parse("[train]\nstage2_steps = \"many\"\n").is_err());
        let again = RunConfig::parse(&c.to_toml()).unwrap();
        assert_eq!(again, c);
        let on_two =
            RunConfig::parse("device = \"cuda:0,cuda:1\"\n[train]\nstage2_steps = 10\n").unwrap();
        assert_eq!(on_two.device.as_ref().unwrap().to_string(), "cuda:0,cuda:1");
        assert_eq!(RunConfig::parse(&on_two.to_toml()).unwrap(), on_two);
        let e = RunConfig::parse("device = \"tpu\"\n").unwrap_err();
        assert!(e.contains("unknown device `tpu`"), "{e}");
    }

    #[test]
    fn a_syntax_error_is_one_line_with_its_line_number() {
        let e = RunConfig::parse("[train]\nstage2_steps = 10\nwindow = = 3\n").unwrap_err();
        assert!(e.starts_with("line 3: ") && !e.contains('\n'), "{e}");
    }
}
