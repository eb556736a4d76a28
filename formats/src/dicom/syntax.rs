//! Transfer syntaxes: how a data set is encoded and how its pixels are compressed.

use super::element::Encoding;

/// How the pixel data (and, for deflate, the whole data set) is compressed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum Compression {
    /// Native (uncompressed) pixels.
    None,
    /// Deflated Explicit VR Little Endian: the data set after the meta information is a raw
    /// DEFLATE stream; pixels are native.
    Deflate,
    /// RLE Lossless (PS3.5 annex G).
    Rle,
    /// JPEG via `jpeg-decoder`: Lossless (process 14, and its selection value 1), and the lossy
    /// Baseline (process 1) and Extended (processes 2 and 4) at 8 bits ([`TransferSyntax::lossy`]).
    Jpeg,
    /// JPEG 2000 (Part 1 codestreams, lossless 5/3 and lossy 9/7) via `rust-j2k`.
    Jpeg2000,
    /// JPEG-LS, lossless and near-lossless (this crate's decoder, `jpeg_ls.rs`).
    JpegLs,
    /// An encapsulated syntax this crate does not decode (HTJ2K, MPEG, …).
    Unsupported,
}

/// A transfer syntax as far as this reader cares.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct TransferSyntax {
    pub uid: String,
    pub encoding: Encoding,
    pub compression: Compression,
}

impl TransferSyntax {
    /// From the UID. Unknown UIDs are read as explicit VR little endian (every encapsulated
    /// syntax is) with [`Compression::Unsupported`] pixels, so their headers still list.
    pub(crate) fn from_uid(uid: &str) -> Self {
        let (encoding, compression) = match uid {
            "1.2.840.10008.1.2" => (Encoding::IMPLICIT_LE, Compression::None),
            "1.2.840.10008.1.2.1" => (Encoding::EXPLICIT_LE, Compression::None),
            "1.2.840.10008.1.2.1.99" => (Encoding::EXPLICIT_LE, Compression::Deflate),
            "1.2.840.10008.1.2.2" => (Encoding::EXPLICIT_BE, Compression::None),
            "1.2.840.10008.1.2.5" => (Encoding::EXPLICIT_LE, Compression::Rle),
            "1.2.840.10008.1.2.4.50"
            | "1.2.840.10008.1.2.4.51"
            | "1.2.840.10008.1.2.4.57"
            | "1.2.840.10008.1.2.4.70" => (Encoding::EXPLICIT_LE, Compression::Jpeg),
            "1.2.840.10008.1.2.4.90" | "1.2.840.10008.1.2.4.91" => (Encoding::EXPLICIT_LE, Compression::Jpeg2000),
            "1.2.840.10008.1.2.4.80" | "1.2.840.10008.1.2.4.81" => (Encoding::EXPLICIT_LE, Compression::JpegLs),
            _ => (Encoding::EXPLICIT_LE, Compression::Unsupported),
        };
        Self { uid: uid.to_owned(), encoding, compression }
    }

    /// Whether the pixels may have been compressed with loss (JPEG Baseline and Extended, JPEG
    /// 2000 "lossy or lossless"): the decoded values approximate the scanner's, as the compression
    /// left them.
    pub(crate) fn lossy(&self) -> bool {
        matches!(
            self.uid.as_str(),
            "1.2.840.10008.1.2.4.50" | "1.2.840.10008.1.2.4.51" | "1.2.840.10008.1.2.4.81" | "1.2.840.10008.1.2.4.91"
        )
    }

    /// The library that decodes these pixels, for notes.
    pub(crate) fn decoder(&self) -> &'static str {
        match self.compression {
            Compression::Jpeg => "jpeg-decoder",
            Compression::Jpeg2000 => "rust-j2k",
            Compression::JpegLs => "this reader's JPEG-LS decoder",
            _ => "this reader",
        }
    }

    /// For a file without meta information: the encoding guessed from its first element.
    pub(crate) fn guessed(encoding: Encoding) -> Self {
        let uid = if encoding.explicit { "1.2.840.10008.1.2.1" } else { "1.2.840.10008.1.2" };
        Self { uid: uid.to_owned(), encoding, compression: Compression::None }
    }

    /// A readable name for messages.
    pub(crate) fn name(&self) -> String {
        let known = match self.uid.as_str() {
            "1.2.840.10008.1.2" => "Implicit VR Little Endian",
            "1.2.840.10008.1.2.1" => "Explicit VR Little Endian",
            "1.2.840.10008.1.2.1.99" => "Deflated Explicit VR Little Endian",
            "1.2.840.10008.1.2.2" => "Explicit VR Big Endian",
            "1.2.840.10008.1.2.5" => "RLE Lossless",
            "1.2.840.10008.1.2.4.50" => "JPEG Baseline",
            "1.2.840.10008.1.2.4.51" => "JPEG Extended",
            "1.2.840.10008.1.2.4.57" => "JPEG Lossless",
            "1.2.840.10008.1.2.4.70" => "JPEG Lossless SV1",
            "1.2.840.10008.1.2.4.80" => "JPEG-LS Lossless",
            "1.2.840.10008.1.2.4.81" => "JPEG-LS Near-Lossless",
            "1.2.840.10008.1.2.4.90" => "JPEG 2000 Lossless",
            "1.2.840.10008.1.2.4.91" => "JPEG 2000",
            _ => "",
        };
        if known.is_empty() { self.uid.clone() } else { format!("{known} ({})", self.uid) }
    }
}
