route: {enabled: true}
