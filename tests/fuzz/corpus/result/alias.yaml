lasercal_result: 1
camera: &k {fu: 1000.0}
closed_form: {camera: *k}
