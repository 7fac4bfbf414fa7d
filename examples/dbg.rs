use ductile::sim::*;
fn main() {
    for f in std::fs::read_dir("../shared/data/meshes").unwrap() {
        let p = f.unwrap().path();
        match load_mesh(&p) {
            Ok(m) => {
                let (lo, hi) = m.mesh.bounding_box();
                println!("{:?}: v {} t {} vol {:.6e} groups {:?} bbox {:?} {:?}", p.file_name().unwrap(), m.mesh.num_vertices(), m.mesh.num_tets(), m.mesh.total_volume(), m.groups.iter().map(|(k,v)| (k.clone(), v.len())).collect::<Vec<_>>(), lo.as_slice(), hi.as_slice());
            }
            Err(e) => println!("{p:?}: {e}"),
        }
    }
}
