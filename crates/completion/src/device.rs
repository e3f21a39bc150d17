//! Where the networks run: the CPU (burn's Flex backend, always built) or a GPU through burn's
//! wgpu backend (only in builds with the crate feature `wgpu`; `--device wgpu`).

use std::fmt;
use std::str::FromStr;

use crate::{CompletionError, Device, Result};

/// The execution device a user asks for (`--device cpu|wgpu`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DeviceChoice {
    /// The CPU (burn's Flex backend, rayon-parallel): the default, and the only one in the
    /// default build.
    #[default]
    Cpu,
    /// The best GPU wgpu finds (Vulkan, Metal or DX12; `CUBECL_WGPU_DEFAULT_DEVICE` overrides),
    /// in builds with the `wgpu` feature.
    Wgpu,
}

impl DeviceChoice {
    /// Whether this build can run on the device.
    pub fn available(self) -> bool {
        match self {
            Self::Cpu => true,
            Self::Wgpu => cfg!(feature = "wgpu"),
        }
    }

    /// The burn device; an error naming the missing feature when this build lacks the backend
    /// (it is a build option, not a runtime probe: whether a GPU answers shows at first use).
    pub fn device(self) -> Result<Device> {
        match self {
            Self::Cpu => Ok(Device::flex()),
            #[cfg(feature = "wgpu")]
            Self::Wgpu => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[cfg(not(feature = "wgpu"))]
            Self::Wgpu => Err(CompletionError::Config(
                "device wgpu: this build has no GPU backend; build with `--features wgpu` \
                 (cargo build --release --features wgpu)"
                    .into(),
            )),
        }
    }
}

impl fmt::Display for DeviceChoice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Cpu => "cpu",
            Self::Wgpu => "wgpu",
        })
    }
}

impl FromStr for DeviceChoice {
    type Err = CompletionError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "cpu" => Ok(Self::Cpu),
            "wgpu" => Ok(Self::Wgpu),
            other => Err(CompletionError::Config(format!("device {other:?}: must be cpu or wgpu"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_the_cpu_is_always_there() {
        for d in [DeviceChoice::Cpu, DeviceChoice::Wgpu] {
            assert_eq!(d.to_string().parse::<DeviceChoice>().unwrap(), d);
        }
        assert!(DeviceChoice::Cpu.available() && DeviceChoice::Cpu.device().is_ok());
        let e = "cuda".parse::<DeviceChoice>().unwrap_err().to_string();
        assert!(e.contains("must be cpu or wgpu"), "{e}");
        // Without the feature the GPU is refused with the way to get it, not a panic.
        if !cfg!(feature = "wgpu") {
            let e = DeviceChoice::Wgpu.device().unwrap_err().to_string();
            assert!(e.contains("--features wgpu"), "{e}");
        }
    }
}
