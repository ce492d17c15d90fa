//! Every WGSL entry point in `shaders/` parses and validates with naga (no GPU needed).

#[test]
fn every_shader_validates() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).expect("shaders/") {
        let path = entry.expect("entry").path();
        if path.extension().is_none_or(|e| e != "wgsl") {
            continue;
        }
        let source = std::fs::read_to_string(&path).expect("readable");
        let module = naga::front::wgsl::parse_str(&source)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&source)));
        let stages: Vec<_> = module.entry_points.iter().map(|e| e.stage).collect();
        assert!(
            stages.contains(&naga::ShaderStage::Vertex)
                && stages.contains(&naga::ShaderStage::Fragment),
            "{}",
            path.display()
        );
        checked += 1;
    }
    assert_eq!(checked, sightline_render::SHADERS.len(), "every shader on disk is built in");
}

#[test]
fn the_built_in_shaders_are_the_files() {
    for (name, source) in sightline_render::SHADERS {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders").join(name);
        assert_eq!(std::fs::read_to_string(path).expect("readable"), source);
    }
}
