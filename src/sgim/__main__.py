from .cli import main

if __name__ == "__main__":  # guarded: sweep workers (spawn / forkserver) import the main module
    main()
